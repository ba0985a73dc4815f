//! Sweeps past one process: a sweep is a list of cases with stable ids,
//! `--shard K/N` runs a part of it, every finished case is appended to a
//! journal (`cases.jsonl`) so a killed run resumes where it stopped, and
//! [`merge`] joins the journals of the shards into the whole sweep.
//!
//! **Case ids.** A sweep numbers its cases 0, 1, ... in one fixed order
//! (each sweep's docs say which), and a case's result depends only on the
//! sweep's parameters (its seed among them) and its id, never on which
//! other cases run in the same process: any split of the cases gives the
//! same per-case results.
//!
//! **Shards.** Shard `K/N` (0 ≤ K < N, 0-based like `$SLURM_ARRAY_TASK_ID`
//! of `--array=0-(N-1)` and a Kubernetes Indexed Job's
//! `$JOB_COMPLETION_INDEX`) holds the cases whose id is K modulo N: cases
//! next to each other differ most in cost (a sweep's innermost loop is the
//! angle, the level or the start), so a round-robin split balances them.
//!
//! **The journal** (JSON Lines, floats in the shortest form that reads back
//! to the same bits):
//!
//! 1. a header: `{"format": "servocell-sweep-cases", "version": 1,
//!    "servocell": "0.1.0", "sweep": "stereo", "shard": "K/N", "cases":
//!    TOTAL, "params": {...}}`, where `cases` counts the whole sweep's
//!    cases and `params` are the sweep's parameters;
//! 2. one line per finished case, in the order they finished: `{"case":
//!    ID, "result": {...}}`.
//!
//! Each line is written with one `write` as its case finishes (so a killed
//! process loses no case it finished) and the file is synced to disk at
//! least once a second and when it is closed (so a crash of the machine
//! loses at most the last second). A kill leaves whole lines and at most
//! one torn last line; resuming drops that line (and redoes its case), and
//! refuses a journal whose header differs from the run's.

use std::collections::BTreeMap;
use std::fmt;
use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use rayon::prelude::*;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::Completed;
use crate::cancel::CancelFlag;

/// The journal's file name in an output folder.
pub const JOURNAL: &str = "cases.jsonl";

/// The format name in a journal's header.
pub const JOURNAL_FORMAT: &str = "servocell-sweep-cases";

/// The journal format's version.
pub const JOURNAL_VERSION: u32 = 1;

/// One part of a sweep: the cases whose id is `index` modulo `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Shard {
    /// K, 0-based.
    pub index: usize,
    /// N, at least 1.
    pub count: usize,
}

impl Shard {
    /// The whole sweep: shard 0/1.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Whether case `id` belongs to this shard.
    pub fn contains(&self, id: usize) -> bool {
        id % self.count == self.index
    }

    /// The ids of this shard's cases among `total`.
    pub fn ids(&self, total: usize) -> impl Iterator<Item = usize> + use<> {
        (self.index..total).step_by(self.count)
    }

    /// Whether this is the whole sweep.
    pub fn is_whole(&self) -> bool {
        self.count == 1
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// The largest N of `--shard K/N`.
pub const MAX_SHARDS: usize = 1_000_000;

/// A `--shard K/N` that does not name a shard.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ShardParseError {
    /// Not of the form `K/N`.
    #[error("'{text}' is not K/N (e.g. 0/4: the first of 4 shards)")]
    NotKOverN {
        /// The text.
        text: String,
    },
    /// K or N is not a whole number.
    #[error("'{part}' in '{text}' is not a whole number")]
    NotAWholeNumber {
        /// The part.
        part: String,
        /// The text.
        text: String,
    },
    /// N is 0 or above [`MAX_SHARDS`].
    #[error("N in '{text}' must be from 1 to {MAX_SHARDS} shards")]
    CountOutOfRange {
        /// The text.
        text: String,
    },
    /// K is not below N.
    #[error(
        "K in '{text}' must be from 0 to {last} (shards are numbered from 0, like $SLURM_ARRAY_TASK_ID of --array=0-{last})"
    )]
    IndexOutOfRange {
        /// The text.
        text: String,
        /// The last shard, N - 1.
        last: usize,
    },
}

impl FromStr for Shard {
    type Err = ShardParseError;
    fn from_str(text: &str) -> Result<Self, ShardParseError> {
        let (index, count) =
            text.trim()
                .split_once('/')
                .ok_or_else(|| ShardParseError::NotKOverN {
                    text: text.to_owned(),
                })?;
        let number = |part: &str| {
            part.trim()
                .parse::<usize>()
                .map_err(|_| ShardParseError::NotAWholeNumber {
                    part: part.to_owned(),
                    text: text.to_owned(),
                })
        };
        let (index, count) = (number(index)?, number(count)?);
        if count == 0 || count > MAX_SHARDS {
            return Err(ShardParseError::CountOutOfRange {
                text: text.to_owned(),
            });
        }
        if index >= count {
            return Err(ShardParseError::IndexOutOfRange {
                text: text.to_owned(),
                last: count - 1,
            });
        }
        Ok(Shard { index, count })
    }
}

impl TryFrom<String> for Shard {
    type Error = ShardParseError;
    fn try_from(text: String) -> Result<Self, ShardParseError> {
        text.parse()
    }
}

impl From<Shard> for String {
    fn from(shard: Shard) -> String {
        shard.to_string()
    }
}

/// A journal's first line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JournalHeader {
    /// [`JOURNAL_FORMAT`].
    pub format: String,
    /// [`JOURNAL_VERSION`].
    pub version: u32,
    /// The servocell version that wrote it.
    pub servocell: String,
    /// Which sweep: `stereo`, `stereo-offset`, `stereo-physics` or `hybrid`.
    pub sweep: String,
    /// The shard this journal holds.
    pub shard: Shard,
    /// The whole sweep's case count.
    pub cases: usize,
    /// The sweep's parameters.
    pub params: serde_json::Value,
}

impl JournalHeader {
    /// The header of `shard` of a sweep called `sweep` with `cases` cases
    /// and parameters `params`.
    pub fn new(
        sweep: &str,
        params: &impl Serialize,
        cases: usize,
        shard: Shard,
    ) -> Result<Self, JournalError> {
        Ok(Self {
            format: JOURNAL_FORMAT.to_owned(),
            version: JOURNAL_VERSION,
            servocell: env!("CARGO_PKG_VERSION").to_owned(),
            sweep: sweep.to_owned(),
            shard,
            cases,
            params: serde_json::to_value(params).map_err(JournalError::Encode)?,
        })
    }

    /// The parameters as the sweep's type.
    pub fn params<P: DeserializeOwned>(&self) -> Result<P, JournalError> {
        P::deserialize(&self.params).map_err(|source| JournalError::Params {
            sweep: self.sweep.clone(),
            source,
        })
    }

    /// What differs between two headers other than the shard, in words
    /// (`None` when they describe the same sweep).
    fn difference(&self, other: &JournalHeader) -> Option<String> {
        if self.sweep != other.sweep {
            return Some(format!(
                "sweep '{}' against '{}'",
                sweep_label(&self.sweep),
                sweep_label(&other.sweep)
            ));
        }
        if self.servocell != other.servocell {
            return Some(format!(
                "servocell {} against {}",
                self.servocell, other.servocell
            ));
        }
        if self.params != other.params {
            let mut keys = Vec::new();
            value_differences("params", &self.params, &other.params, &mut keys);
            return Some(keys.join("; "));
        }
        if self.cases != other.cases {
            return Some(format!("{} cases against {}", self.cases, other.cases));
        }
        None
    }
}

/// A journal's sweep as its command names it: the eye-in-hand sweep's
/// journals keep the format name `hybrid` from before the tasks' words
/// were settled (so that they still resume and merge), and a message says
/// `eye-in-hand`.
fn sweep_label(name: &str) -> &str {
    if name == super::eye_in_hand::EyeInHandSweep::NAME {
        "eye-in-hand"
    } else {
        name
    }
}

/// The dotted keys at which `a` and `b` differ, with both values.
fn value_differences(
    at: &str,
    a: &serde_json::Value,
    b: &serde_json::Value,
    out: &mut Vec<String>,
) {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(a), Value::Object(b)) => {
            let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
            for key in keys {
                let null = Value::Null;
                value_differences(
                    &format!("{at}.{key}"),
                    a.get(key).unwrap_or(&null),
                    b.get(key).unwrap_or(&null),
                    out,
                );
            }
        }
        _ if a != b => {
            let short = |v: &Value| {
                let text = v.to_string();
                if text.len() > 80 {
                    format!("{}...", &text[..text.floor_char_boundary(77)])
                } else {
                    text
                }
            };
            out.push(format!("{at} is {} against {}", short(a), short(b)));
        }
        _ => {}
    }
}

/// One case line of a journal.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CaseLine<R> {
    case: usize,
    result: R,
}

/// Why a journal could not be written, read, resumed or merged.
#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    /// The file system said no.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: io::Error,
    },
    /// A value would not serialise.
    #[error("cannot encode a journal line: {0}")]
    Encode(#[source] serde_json::Error),
    /// A line other than the last does not parse.
    #[error("{path}, line {line}: {problem}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        #[source]
        problem: JournalLineError,
    },
    /// Resuming with other parameters than the journal's.
    #[error(
        "--resume: {path} holds another sweep ({difference}); rerun with the same flags, or without --resume (and with --overwrite) to start afresh"
    )]
    Mismatch {
        /// The journal.
        path: PathBuf,
        /// What differs.
        difference: String,
    },
    /// Resuming with another `--shard`.
    #[error("--resume: {path} holds shard {found}, not {wanted}")]
    OtherShard {
        /// The journal.
        path: PathBuf,
        /// The journal's shard.
        found: Shard,
        /// The run's.
        wanted: Shard,
    },
    /// The parameters of a journal do not describe a sweep this version runs.
    #[error("the parameters of the {sweep} sweep in the journal do not parse: {source}")]
    Params {
        /// The sweep.
        sweep: String,
        /// Why.
        source: serde_json::Error,
    },
    /// Two journals of a merge describe different sweeps.
    #[error("{first} and {second} are shards of different sweeps: {difference}")]
    Different {
        /// One folder.
        first: PathBuf,
        /// The other.
        second: PathBuf,
        /// What differs.
        difference: String,
    },
    /// A case appears twice in a merge.
    #[error("case {case} is in both {first} and {second}: give each shard once")]
    Duplicate {
        /// The case id.
        case: usize,
        /// Where it was first.
        first: PathBuf,
        /// Where it was again.
        second: PathBuf,
    },
    /// Cases are missing from a merge.
    #[error("{missing} of the {total} cases are missing (ids {ids}): {hint}")]
    Missing {
        /// How many.
        missing: usize,
        /// The sweep's case count.
        total: usize,
        /// The first missing ids.
        ids: String,
        /// Which shards to finish or add.
        hint: String,
    },
    /// Nothing to merge: no folder was given.
    #[error("no output folder given")]
    NoFolder,
    /// A folder to merge holds no journal.
    #[error(
        "{dir} holds no {JOURNAL}: not the output folder of a sweep (or of a servocell older than sharding)"
    )]
    NoJournal {
        /// The folder.
        dir: PathBuf,
    },
    /// A journal to merge has no header (its shard was stopped before it
    /// started).
    #[error(
        "{path} has no header: its shard was stopped before it started; run it again with --resume"
    )]
    NoHeader {
        /// The journal.
        path: PathBuf,
    },
}

/// What is wrong with one line of a journal ([`JournalError::Corrupt`]).
#[derive(Debug, thiserror::Error)]
pub enum JournalLineError {
    /// The first line is not a journal header.
    #[error("not a journal header: {0}")]
    NotAHeader(#[source] serde_json::Error),
    /// The first line has no end within the first MiB.
    #[error("not a journal header: no line end in its first {MAX_HEADER_BYTES} bytes")]
    HeaderTooLong,
    /// The header is of another format or version.
    #[error(
        "format {format} version {version}, expected {JOURNAL_FORMAT} version {JOURNAL_VERSION}"
    )]
    Format {
        /// The header's format.
        format: String,
        /// Its version.
        version: u32,
    },
    /// The file is empty.
    #[error("empty journal: no header")]
    Empty,
    /// A line after the header is not a case line.
    #[error("not a case line: {0}")]
    NotACase(#[source] serde_json::Error),
    /// A case id out of range.
    #[error("{path}: case {case} is not below the sweep's {total} cases")]
    OutOfRange {
        /// The journal.
        path: PathBuf,
        /// The id.
        case: usize,
        /// The count.
        total: usize,
    },
    /// A case in a journal of another shard.
    #[error("{path}: case {case} does not belong to shard {shard}")]
    WrongShard {
        /// The journal.
        path: PathBuf,
        /// The id.
        case: usize,
        /// The journal's shard.
        shard: Shard,
    },
    /// A case given twice.
    #[error("case {0} appears twice")]
    Twice(usize),
}

/// An open journal, appending one line per finished case.
#[derive(Debug)]
pub struct Journal {
    file: File,
    path: PathBuf,
    /// When the file was last synced to disk.
    synced: Instant,
}

/// The longest a written line waits to be synced to disk.
const SYNC_EVERY: Duration = Duration::from_secs(1);

impl Drop for Journal {
    fn drop(&mut self) {
        let _ = self.file.sync_data();
    }
}

/// A journal read back: its header and its cases by id (the torn last line
/// of a killed writer left out).
#[derive(Debug)]
pub struct JournalContents<R> {
    /// The header.
    pub header: JournalHeader,
    /// The finished cases, by id.
    pub cases: BTreeMap<usize, R>,
    /// The length of the file up to the end of its last whole line.
    valid_len: u64,
    /// Whether a torn last line was left out.
    pub torn: bool,
}

fn io_error(path: &Path) -> impl Fn(io::Error) -> JournalError + '_ {
    move |source| JournalError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Reads the journal at `path`. Only the last line may be torn (no newline
/// at its end, or not parsing): it is left out and reported in `torn`;
/// any other bad line is an error naming it.
pub fn read_journal<R: DeserializeOwned>(path: &Path) -> Result<JournalContents<R>, JournalError> {
    let bytes = fs::read(path).map_err(io_error(path))?;
    let corrupt = |line: usize, problem: JournalLineError| JournalError::Corrupt {
        path: path.to_path_buf(),
        line,
        problem,
    };
    let mut header: Option<JournalHeader> = None;
    let mut cases = BTreeMap::new();
    let mut valid_len = 0u64;
    let mut torn = false;
    let mut offset = 0usize;
    let mut number = 0usize;
    while offset < bytes.len() {
        number += 1;
        let (line, complete) = match bytes[offset..].iter().position(|&b| b == b'\n') {
            Some(end) => (&bytes[offset..offset + end], true),
            None => (&bytes[offset..], false),
        };
        let next = offset + line.len() + usize::from(complete);
        let last = next >= bytes.len();
        let parsed: Result<(), JournalLineError> = if header.is_none() {
            serde_json::from_slice::<JournalHeader>(line)
                .map_err(JournalLineError::NotAHeader)
                .and_then(|h| {
                    if h.format != JOURNAL_FORMAT || h.version != JOURNAL_VERSION {
                        Err(JournalLineError::Format {
                            format: h.format,
                            version: h.version,
                        })
                    } else {
                        header = Some(h);
                        Ok(())
                    }
                })
        } else {
            serde_json::from_slice::<CaseLine<R>>(line)
                .map_err(JournalLineError::NotACase)
                .and_then(|case| {
                    let h = header.as_ref().expect("the header came first");
                    if case.case >= h.cases {
                        return Err(JournalLineError::OutOfRange {
                            path: path.to_path_buf(),
                            case: case.case,
                            total: h.cases,
                        });
                    }
                    if !h.shard.contains(case.case) {
                        return Err(JournalLineError::WrongShard {
                            path: path.to_path_buf(),
                            case: case.case,
                            shard: h.shard,
                        });
                    }
                    if cases.insert(case.case, case.result).is_some() {
                        return Err(JournalLineError::Twice(case.case));
                    }
                    Ok(())
                })
        };
        match parsed {
            Ok(()) if complete => valid_len = next as u64,
            // A whole record without its newline: the writer was killed
            // between the two; dropped below, so its case runs again.
            Ok(()) => torn = true,
            Err(_) if last && header.is_some() => {
                torn = true;
            }
            Err(problem) => return Err(corrupt(number, problem)),
        }
        offset = next;
    }
    let header = header.ok_or_else(|| corrupt(1, JournalLineError::Empty))?;
    if torn && valid_len < bytes.len() as u64 {
        // The torn line's case (if it parsed) is redone: drop it.
        let text = &bytes[valid_len as usize..];
        if let Ok(case) = serde_json::from_slice::<CaseLine<serde_json::Value>>(text) {
            cases.remove(&case.case);
        }
    }
    Ok(JournalContents {
        header,
        cases,
        valid_len,
        torn,
    })
}

/// The header of the journal at `path`: `None` when there is no file, or
/// it is empty or holds no whole first line (a kill between creating it and
/// writing its header leaves that); an error when its first line is whole
/// but not a journal header of this format.
pub(crate) fn read_journal_header(path: &Path) -> Result<Option<JournalHeader>, JournalError> {
    use std::io::{BufRead, Read};
    let file = match File::open(path) {
        Ok(file) => file,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io_error(path)(e)),
    };
    // A header is a few kilobytes; a bound keeps a huge file without a
    // newline (not a journal) from being read whole.
    let mut first = Vec::new();
    io::BufReader::new(file)
        .take(MAX_HEADER_BYTES)
        .read_until(b'\n', &mut first)
        .map_err(io_error(path))?;
    if first.last() != Some(&b'\n') {
        if first.len() as u64 >= MAX_HEADER_BYTES {
            return Err(JournalError::Corrupt {
                path: path.to_path_buf(),
                line: 1,
                problem: JournalLineError::HeaderTooLong,
            });
        }
        return Ok(None);
    }
    let header: JournalHeader =
        serde_json::from_slice(&first).map_err(|e| JournalError::Corrupt {
            path: path.to_path_buf(),
            line: 1,
            problem: JournalLineError::NotAHeader(e),
        })?;
    if header.format != JOURNAL_FORMAT || header.version != JOURNAL_VERSION {
        return Err(JournalError::Corrupt {
            path: path.to_path_buf(),
            line: 1,
            problem: JournalLineError::Format {
                format: header.format,
                version: header.version,
            },
        });
    }
    Ok(Some(header))
}

/// The longest journal header line read (its parameters are a few kB).
const MAX_HEADER_BYTES: u64 = 1 << 20;

impl Journal {
    /// Starts the journal `dir/cases.jsonl` afresh with `header`.
    pub fn create(dir: &Path, header: &JournalHeader) -> Result<Self, JournalError> {
        let path = dir.join(JOURNAL);
        let file = File::create(&path).map_err(io_error(&path))?;
        let mut journal = Self {
            file,
            path,
            synced: Instant::now(),
        };
        journal.write_line(header)?;
        journal.file.sync_data().map_err(io_error(&journal.path))?;
        Ok(journal)
    }

    /// Opens `dir/cases.jsonl` to continue it: the finished cases are read
    /// back (a torn last line is cut off, so its case runs again), and a
    /// journal of another sweep or shard is refused. Without a journal in
    /// `dir`, starts one.
    pub fn resume<R: DeserializeOwned>(
        dir: &Path,
        header: &JournalHeader,
    ) -> Result<(Self, BTreeMap<usize, R>), JournalError> {
        let path = dir.join(JOURNAL);
        // The header first, before any case line is parsed as this sweep's
        // result type: another sweep's journal is named as such.
        let found = match read_journal_header(&path)? {
            // No journal, an empty one, or one torn inside its header: a
            // kill before the header was whole, so nothing was done yet.
            None => return Ok((Self::create(dir, header)?, BTreeMap::new())),
            Some(found) => found,
        };
        if let Some(difference) = found.difference(header) {
            return Err(JournalError::Mismatch { path, difference });
        }
        if found.shard != header.shard {
            return Err(JournalError::OtherShard {
                path,
                found: found.shard,
                wanted: header.shard,
            });
        }
        let contents = read_journal::<R>(&path)?;
        let file = OpenOptions::new()
            .write(true)
            .open(&path)
            .map_err(io_error(&path))?;
        file.set_len(contents.valid_len).map_err(io_error(&path))?;
        let mut file = file;
        use std::io::Seek;
        file.seek(io::SeekFrom::End(0)).map_err(io_error(&path))?;
        file.sync_data().map_err(io_error(&path))?;
        Ok((
            Self {
                file,
                path,
                synced: Instant::now(),
            },
            contents.cases,
        ))
    }

    /// Appends case `id`'s `result` as one line (written when this returns,
    /// synced to disk within a second).
    pub fn append<R: Serialize>(&mut self, id: usize, result: &R) -> Result<(), JournalError> {
        self.write_line(&CaseLine { case: id, result })
    }

    fn write_line(&mut self, value: &impl Serialize) -> Result<(), JournalError> {
        let mut line = serde_json::to_vec(value).map_err(JournalError::Encode)?;
        line.push(b'\n');
        let path = &self.path;
        self.file.write_all(&line).map_err(io_error(path))?;
        if self.synced.elapsed() >= SYNC_EVERY {
            self.file.sync_data().map_err(io_error(path))?;
            self.synced = Instant::now();
        }
        Ok(())
    }
}

/// A shard of a sweep, ready to run: its journal, the cases it already
/// finished and the ones still to run.
#[derive(Debug)]
pub struct ShardRun<R> {
    journal: Mutex<Journal>,
    /// The cases already in the journal (resumed), by id.
    pub done: BTreeMap<usize, R>,
    /// The shard's cases still to run, in id order.
    pub pending: Vec<usize>,
    /// The shard.
    pub shard: Shard,
    /// The whole sweep's case count.
    pub total: usize,
}

impl<R: Serialize + DeserializeOwned + Send> ShardRun<R> {
    /// Opens the journal in `dir` for `shard` of the sweep `header`
    /// describes: afresh, or with `resume` continuing the one there.
    pub fn open(dir: &Path, header: &JournalHeader, resume: bool) -> Result<Self, JournalError> {
        let (journal, done) = if resume {
            Journal::resume::<R>(dir, header)?
        } else {
            (Journal::create(dir, header)?, BTreeMap::new())
        };
        let pending = header
            .shard
            .ids(header.cases)
            .filter(|id| !done.contains_key(id))
            .collect();
        Ok(Self {
            journal: Mutex::new(journal),
            done,
            pending,
            shard: header.shard,
            total: header.cases,
        })
    }

    /// The shard's case count.
    pub fn shard_cases(&self) -> usize {
        self.shard.ids(self.total).count()
    }

    /// Runs the pending cases (in parallel over the cores, or one after the
    /// other), appending each to the journal as it finishes; cases not
    /// started once `cancel` is set are left out. Returns every case of
    /// the shard that is done (the resumed ones too), in id order.
    pub fn run<E: Send + From<JournalError>>(
        self,
        parallel: bool,
        cancel: &CancelFlag,
        run: impl Fn(usize) -> Result<R, E> + Sync,
    ) -> Result<Completed<(usize, R)>, E> {
        let one = |id: usize| -> Result<Option<(usize, R)>, E> {
            if cancel.is_cancelled() {
                return Ok(None);
            }
            let result = run(id)?;
            self.journal
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .append(id, &result)?;
            Ok(Some((id, result)))
        };
        let ran: Vec<Option<(usize, R)>> = if parallel {
            self.pending
                .par_iter()
                .map(|&id| one(id))
                .collect::<Result<_, E>>()?
        } else {
            self.pending
                .iter()
                .map(|&id| one(id))
                .collect::<Result<_, E>>()?
        };
        let mut done = self.done;
        let mut skipped = 0;
        for case in ran {
            match case {
                Some((id, result)) => {
                    done.insert(id, result);
                }
                None => skipped += 1,
            }
        }
        Ok(Completed {
            rows: done.into_iter().collect(),
            skipped,
        })
    }
}

/// The journals of `dirs` merged into the whole sweep: the header (of
/// shard 0/1) and every case in id order. Refuses journals of different
/// sweeps, a case given twice, and missing cases.
pub fn merge<R: DeserializeOwned>(
    dirs: &[PathBuf],
) -> Result<(JournalHeader, Vec<(usize, R)>), JournalError> {
    let mut header: Option<(JournalHeader, PathBuf)> = None;
    let mut cases: BTreeMap<usize, (R, usize)> = BTreeMap::new();
    let mut shards: Vec<Shard> = Vec::new();
    for (index, dir) in dirs.iter().enumerate() {
        let path = dir.join(JOURNAL);
        if !path.exists() {
            return Err(JournalError::NoJournal { dir: dir.clone() });
        }
        // The headers are compared before any case line is parsed, so a
        // folder of another sweep is named as such.
        let found = read_journal_header(&path)?
            .ok_or_else(|| JournalError::NoHeader { path: path.clone() })?;
        match &header {
            None => header = Some((found, dir.clone())),
            Some((first, first_dir)) => {
                if let Some(difference) = first.difference(&found) {
                    return Err(JournalError::Different {
                        first: first_dir.clone(),
                        second: dir.clone(),
                        difference,
                    });
                }
            }
        }
        let contents = read_journal::<R>(&path)?;
        if contents.torn {
            eprintln!(
                "report: {}: left out a torn last line (a killed writer); its case is missing",
                path.display()
            );
        }
        shards.push(contents.header.shard);
        for (id, result) in contents.cases {
            if let Some((_, first)) = cases.get(&id) {
                return Err(JournalError::Duplicate {
                    case: id,
                    first: dirs[*first].clone(),
                    second: dir.clone(),
                });
            }
            cases.insert(id, (result, index));
        }
    }
    let (mut header, _) = header.ok_or(JournalError::NoFolder)?;
    // Counted, never listed: a header may claim any number of cases.
    let present = cases.range(..header.cases).count();
    let missing = header.cases - present;
    if missing > 0 {
        let mut ids: Vec<String> = (0..header.cases)
            .filter(|id| !cases.contains_key(id))
            .take(10)
            .map(|id| id.to_string())
            .collect();
        if missing > 10 {
            ids.push("...".to_owned());
        }
        let present_ids: Vec<usize> = cases.range(..header.cases).map(|(id, _)| *id).collect();
        return Err(JournalError::Missing {
            missing,
            total: header.cases,
            ids: ids.join(", "),
            hint: missing_hint(&shards, header.cases, &present_ids),
        });
    }
    header.shard = Shard::WHOLE;
    Ok((
        header,
        cases.into_iter().map(|(id, (r, _))| (id, r)).collect(),
    ))
}

/// The most shards a hint names the owners of (beyond, it says what to do
/// without them).
const MAX_HINTED_SHARDS: usize = 100_000;

/// Which shards hold the missing cases of `total`, given the journals'
/// `shards` and the ids `present`: the round-robin owner `k` of case `id`
/// is `id mod count`, and owns ⌈(total − k) / count⌉ of the cases.
fn missing_hint(shards: &[Shard], total: usize, present: &[usize]) -> String {
    let count = shards[0].count;
    if shards.iter().any(|shard| shard.count != count) || count > MAX_HINTED_SHARDS {
        return "finish the shards given (--resume) or add the missing ones".to_owned();
    }
    let mut held = vec![0usize; count];
    for id in present {
        held[id % count] += 1;
    }
    let owners: Vec<usize> = (0..count.min(total))
        .filter(|&k| held[k] < (total - k).div_ceil(count))
        .collect();
    let list = |given: bool| -> Vec<String> {
        let of: Vec<&usize> = owners
            .iter()
            .filter(|&&k| shards.iter().any(|s| s.index == k) == given)
            .collect();
        let mut names: Vec<String> = of.iter().take(10).map(|k| format!("{k}/{count}")).collect();
        if of.len() > 10 {
            names.push(format!("... ({} shards)", of.len()));
        }
        names
    };
    let (unfinished, absent) = (list(true), list(false));
    let mut parts = Vec::new();
    if !absent.is_empty() {
        parts.push(format!("shards {} were not given", absent.join(", ")));
    }
    if !unfinished.is_empty() {
        parts.push(format!(
            "shards {} are unfinished (rerun them with --resume)",
            unfinished.join(", ")
        ));
    }
    parts.join("; ")
}

/// How a report's cases were run, for its summary.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Timing {
    /// By this process (with some cases resumed from its journal).
    Run {
        /// Wall-clock time of this process's work, s.
        wall_time_s: f64,
        /// Worker threads.
        threads: usize,
        /// Cases taken from the journal instead of run.
        resumed_cases: usize,
    },
    /// Merged from shards by `servocell report`.
    Merged {
        /// Journals merged.
        shards: usize,
    },
}

impl Timing {
    /// The summary's sentence on the work, given what was computed (e.g.
    /// `1344 trajectories`) and its count.
    /// `digits` after the point for the time.
    pub fn sentence(&self, what: &str, count: usize, digits: usize) -> String {
        match *self {
            Timing::Run {
                wall_time_s,
                threads,
                resumed_cases: 0,
            } => format!(
                "{count} {what} in {wall_time_s:.digits$} s on {threads} threads of {}: {:.0} {what}/s.",
                crate::machine::describe(),
                count as f64 / wall_time_s.max(1e-9)
            ),
            Timing::Run {
                wall_time_s,
                threads,
                resumed_cases,
            } => format!(
                "{count} {what}; {resumed_cases} cases resumed from {JOURNAL}, the rest run in {wall_time_s:.digits$} s on {threads} threads of {}.",
                crate::machine::describe()
            ),
            Timing::Merged { shards } => format!(
                "{count} {what}, merged by `servocell report` from {shards} shard journal{}.",
                if shards == 1 { "" } else { "s" }
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_journal_is_one_of_the_outputs_a_folder_claim_knows() {
        assert!(crate::output::OUTPUTS.contains(&JOURNAL));
    }

    #[test]
    fn shards_are_0_based_and_partition_the_cases() {
        assert_eq!("2/4".parse::<Shard>(), Ok(Shard { index: 2, count: 4 }));
        for bad in ["4/4", "1/0", "-1/3", "1", "a/b", "0/2000000"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        let mut seen = vec![0; 11];
        for index in 0..3 {
            for id in (Shard { index, count: 3 }).ids(11) {
                seen[id] += 1;
            }
        }
        assert_eq!(seen, vec![1; 11]);
    }

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("servocell-shard-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn header(shard: Shard, seed: u64) -> JournalHeader {
        JournalHeader::new("test", &serde_json::json!({"seed": seed}), 7, shard).unwrap()
    }

    #[test]
    fn a_torn_last_line_is_dropped_and_redone_on_resume() {
        let dir = scratch("torn");
        let h = header(Shard::WHOLE, 1);
        let mut journal = Journal::create(&dir, &h).unwrap();
        journal.append(0, &10.5f64).unwrap();
        journal.append(3, &13.5f64).unwrap();
        drop(journal);
        // A writer killed mid-line.
        let mut file = OpenOptions::new()
            .append(true)
            .open(dir.join(JOURNAL))
            .unwrap();
        file.write_all(b"{\"case\": 5, \"res").unwrap();
        drop(file);
        let run = ShardRun::<f64>::open(&dir, &h, true).unwrap();
        assert_eq!(run.done.keys().copied().collect::<Vec<_>>(), vec![0, 3]);
        assert_eq!(run.pending, vec![1, 2, 4, 5, 6]);
        let done = run
            .run(false, &CancelFlag::new(), |id| {
                Ok::<_, JournalError>(id as f64 + 10.5)
            })
            .unwrap();
        assert_eq!(done.rows.len(), 7);
        let contents = read_journal::<f64>(&dir.join(JOURNAL)).unwrap();
        assert!(!contents.torn);
        assert_eq!(contents.cases.len(), 7);
        // Another seed, or another shard, is refused.
        let other = ShardRun::<f64>::open(&dir, &header(Shard::WHOLE, 2), true).unwrap_err();
        assert!(
            other.to_string().contains("params.seed is 1 against 2"),
            "{other}"
        );
        let shard = ShardRun::<f64>::open(&dir, &header(Shard { index: 0, count: 2 }, 1), true)
            .unwrap_err();
        assert!(shard.to_string().contains("shard 0/1, not 0/2"), "{shard}");
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_merge_refuses_duplicate_missing_and_foreign_cases() {
        let dirs: Vec<PathBuf> = (0..3).map(|k| scratch(&format!("merge{k}"))).collect();
        for (k, dir) in dirs.iter().enumerate() {
            let shard = Shard { index: k, count: 3 };
            let mut journal = Journal::create(dir, &header(shard, 1)).unwrap();
            for id in shard.ids(7) {
                journal.append(id, &(id as f64)).unwrap();
            }
        }
        let (merged, cases) = merge::<f64>(&dirs).unwrap();
        assert_eq!(merged.shard, Shard::WHOLE);
        assert_eq!(
            cases.iter().map(|c| c.0).collect::<Vec<_>>(),
            (0..7).collect::<Vec<_>>()
        );
        let missing = merge::<f64>(&dirs[..2]).unwrap_err().to_string();
        assert!(
            missing.contains("2 of the 7 cases are missing (ids 2, 5): shards 2/3 were not given"),
            "{missing}"
        );
        let twice = merge::<f64>(&[dirs[0].clone(), dirs[1].clone(), dirs[0].clone()])
            .unwrap_err()
            .to_string();
        assert!(twice.contains("case 0 is in both"), "{twice}");
        let foreign = scratch("merge-foreign");
        Journal::create(&foreign, &header(Shard { index: 2, count: 3 }, 9)).unwrap();
        let different = merge::<f64>(&[dirs[0].clone(), dirs[1].clone(), foreign.clone()])
            .unwrap_err()
            .to_string();
        assert!(
            different.contains("params.seed is 1 against 9"),
            "{different}"
        );
        for dir in dirs.iter().chain([&foreign]) {
            let _ = fs::remove_dir_all(dir);
        }
    }
}
