//! The `rerun` feature's tests (`run --rerun FILE.rrd`), decoded with
//! rerun's own decoder. A test binary of its own, built only with the
//! feature (`cargo test --release --features rerun --test rerun`, as
//! scripts/test-rerun.sh does): the integration tests compiled again with
//! the feature, unoptimised, took 28 s of that stage for these two.

#[path = "integration/command.rs"]
mod command;
#[path = "integration/common.rs"]
mod common;

use std::path::{Path, PathBuf};

use command::{
    assert_succeeded, interrupt_when, leftovers, saved_frame, scratch, servocell, stereo_asset,
};

/// What a `.rrd` file holds, decoded with rerun's own decoder: per entity
/// path, the rows logged on the timeline and whether it has static data,
/// and the timeline's last time.
struct Recording {
    rows: std::collections::BTreeMap<String, usize>,
    static_entities: std::collections::BTreeSet<String>,
    last_s: f64,
}

impl Recording {
    fn decode(path: &Path) -> Self {
        use re_sdk::log::{Chunk, LogMsg};
        let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut recording = Recording {
            rows: Default::default(),
            static_entities: Default::default(),
            last_s: f64::NEG_INFINITY,
        };
        let timeline = re_sdk::TimelineName::try_new("sim_time").unwrap();
        for msg in re_log_encoding::DecoderApp::decode_lazy(std::io::BufReader::new(file)) {
            let LogMsg::ArrowMsg(_, arrow) = msg.unwrap() else {
                continue;
            };
            let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
            let entity = chunk.entity_path().to_string();
            let entity = entity.trim_start_matches('/').to_owned();
            if chunk.is_static() {
                recording.static_entities.insert(entity);
                continue;
            }
            let times = chunk
                .timelines()
                .get(&timeline)
                .expect("on the sim_time timeline");
            recording.last_s = recording
                .last_s
                .max(times.time_range().max().as_i64() as f64 * 1e-9);
            *recording.rows.entry(entity).or_default() += chunk.num_rows();
        }
        recording
    }

    fn rows(&self, entity: &str) -> usize {
        self.rows.get(entity).copied().unwrap_or(0)
    }

    /// The entities right under `prefix`, with their rows.
    fn under(&self, prefix: &str) -> Vec<(String, usize)> {
        self.rows
            .iter()
            .filter_map(|(entity, rows)| {
                let rest = entity.strip_prefix(prefix)?;
                (!rest.contains('/')).then(|| (rest.to_owned(), *rows))
            })
            .collect()
    }
}

/// `run --rerun FILE.rrd` writes a recording rerun's decoder reads back:
/// every link's pose, every camera's pose and pinhole each cycle, the
/// images on their stride, the features and the time series, on the
/// simulated time.
#[test]
fn run_writes_a_rerun_recording_that_decodes() {
    let out = scratch("run-rerun");
    let file = out.with_extension("rrd");
    let _ = std::fs::remove_file(&file);
    assert_succeeded(&servocell(&[
        "run",
        &stereo_asset(),
        "--out",
        out.to_str().unwrap(),
        "--set",
        "task.duration_s=0.5",
        "--set",
        "runtime.frame_stride=0",
        "--set",
        "runtime.animation_stride=0",
        "--rerun",
        file.to_str().unwrap(),
    ]));
    let recording = Recording::decode(&file);
    // 0.5 s at 30 Hz: 16 cycles, the images of every third (0, 3, ..., 15).
    let cycles = 16;
    assert!(
        (recording.last_s - 0.5).abs() < 1e-6,
        "{}",
        recording.last_s
    );
    let links = recording.under("world/arm/links/");
    assert!(links.len() >= 7, "{links:?}");
    for (link, rows) in &links {
        assert_eq!(*rows, cycles, "{link}");
        assert!(
            recording
                .static_entities
                .contains(&format!("world/arm/links/{link}")),
            "{link} has no axes"
        );
    }
    assert_eq!(recording.rows("world/arm/skeleton"), cycles);
    for camera in ["stereo_left", "stereo_right", "wrist"] {
        let entity = format!("world/cameras/{camera}");
        // A transform and a pinhole each cycle.
        assert_eq!(recording.rows(&entity), 2 * cycles, "{camera}");
        assert_eq!(recording.rows(&format!("{entity}/image")), 6, "{camera}");
    }
    for camera in ["stereo_left", "stereo_right"] {
        for points in ["detected", "desired"] {
            let entity = format!("world/cameras/{camera}/image/{points}");
            assert_eq!(recording.rows(&entity), cycles, "{entity}");
        }
    }
    // The stereo task reads no wrist features.
    assert_eq!(recording.rows("world/cameras/wrist/image/detected"), 0);
    assert_eq!(recording.rows("series/true_error_mm"), cycles);
    let image_error = recording.rows("series/image_error_px");
    assert!(image_error > 0 && image_error <= cycles, "{image_error}");
    let joints = recording.under("series/joint_velocity/");
    assert_eq!(joints.len(), 6, "{joints:?}");
    assert!(joints.iter().all(|(_, rows)| *rows == cycles), "{joints:?}");
    assert!(recording.static_entities.contains("world"));
    // No temporary file of it is left beside it.
    let name = file.file_name().unwrap().to_string_lossy().to_string();
    let temporaries: Vec<_> = std::fs::read_dir(file.parent().unwrap())
        .unwrap()
        .flatten()
        .filter(|entry| {
            let entry = entry.file_name().to_string_lossy().to_string();
            entry.starts_with(&format!(".{name}."))
        })
        .collect();
    assert!(temporaries.is_empty(), "{temporaries:?}");
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_file(&file);
}

/// Ctrl-C leaves a whole recording of what ran (the scenario key's, in the
/// output folder), and no temporary file.
#[test]
fn an_interrupted_run_leaves_a_whole_rerun_recording() {
    let out = scratch("run-rerun-interrupted");
    // Every frame set saved: frame set 1's PNG on disk means the first
    // cycle is done and the second under way (lockstep checks for the
    // signal after a cycle's row), so at least two cycles are recorded.
    interrupt_when(
        &[
            "run",
            &stereo_asset(),
            "--set",
            "task.duration_s=120",
            "--set",
            "task.settle_s=0",
            "--set",
            "runtime.frame_stride=1",
            "--set",
            "runtime.animation_stride=0",
            "--set",
            "runtime.rerun=recording.rrd",
        ],
        &out,
        "frame set 1 saved as PNG",
        |out| saved_frame(out, 1),
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let simulated = summary["sim_time_s"].as_f64().unwrap();
    let recording = Recording::decode(&out.join("recording.rrd"));
    // Every cycle that ran is in it.
    let cycles = summary["cycles"]
        .as_object()
        .unwrap()
        .values()
        .map(|n| n.as_u64().unwrap() as usize)
        .sum::<usize>();
    assert!(cycles > 1, "{cycles}");
    assert_eq!(recording.rows("series/true_error_mm"), cycles);
    // Up to the last cycle of the log (the timeline is in nanoseconds).
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    let last_row_s: f64 = log
        .lines()
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(last_row_s > 0.0 && last_row_s <= simulated, "{last_row_s}");
    assert!(
        (recording.last_s - last_row_s).abs() < 1e-6,
        "{}",
        recording.last_s
    );
    assert_eq!(leftovers(&out), Vec::<PathBuf>::new());
    let _ = std::fs::remove_dir_all(&out);
}
