//! The read-back stage: map every page's read-back buffer, wait for the
//! GPU and the map callbacks, then copy each view's rows out of its page
//! into its frame (or lend them, in place, to an inspector).

use std::sync::mpsc;

use super::super::target::{GpuTarget, View, padded_stride};
use super::super::{Readout, RenderError, ViewId, Views};
use super::{GPU_TIMEOUT, Inspect, Renderer};
use crate::image::RgbaView;

/// The map callbacks' reports: page index and outcome.
pub(super) type MapReports = mpsc::Receiver<(usize, Result<(), wgpu::BufferAsyncError>)>;

/// A page that could not be read back, and why.
pub(super) type PageFailure = (usize, String);

/// Asks for every read page's read-back range to be mapped for reading once
/// the submitted work is done; each callback reports on the returned
/// channel.
pub(super) fn map_pages(pages: &[GpuTarget]) -> MapReports {
    let (sender, receiver) = mpsc::channel();
    for (i, page) in pages.iter().enumerate() {
        let Some(range) = page.readback_range.clone() else {
            continue;
        };
        let sender = sender.clone();
        page.readback
            .slice(range)
            .map_async(wgpu::MapMode::Read, move |result| {
                let _ = sender.send((i, result));
            });
    }
    receiver
}

impl Renderer {
    /// Waits for `submission` and for the `pages` map callbacks: which
    /// pages are mapped, and the first page that failed to map. Only a
    /// failed wait for the device is an error here.
    pub(super) fn wait_for_maps(
        &self,
        submission: wgpu::SubmissionIndex,
        reports: &MapReports,
        pages: &[GpuTarget],
    ) -> Result<(Vec<bool>, Option<PageFailure>), RenderError> {
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(submission),
                timeout: Some(GPU_TIMEOUT),
            })
            .map_err(|e| RenderError::Gpu {
                what: "waiting for the frame",
                detail: e.to_string(),
            })?;
        // The map callbacks run inside some thread's poll; ours has
        // returned, so they have run or are running.
        let mut mapped = vec![false; pages.len()];
        let mut failure = None;
        for _ in pages.iter().filter(|page| page.readback_range.is_some()) {
            match reports.recv_timeout(GPU_TIMEOUT) {
                Ok((i, Ok(()))) => mapped[i] = true,
                Ok((i, Err(e))) => {
                    failure.get_or_insert((i, e.to_string()));
                }
                Err(e) => {
                    failure.get_or_insert((0, format!("no map callback: {e}")));
                    break;
                }
            }
        }
        Ok((mapped, failure))
    }
}

/// Reads every mapped page: each view's rows copied into its frame, or,
/// with `inspect`, lent to it straight from the mapped buffer. Unmaps the
/// pages; returns the first page whose mapped range could not be had.
pub(super) fn read_pages(
    views: &mut Views,
    mapped: &[bool],
    mut inspect: Option<&mut Inspect<'_>>,
) -> Option<PageFailure> {
    let mut copy_error = None;
    let Views {
        pages, views: list, ..
    } = views;
    for (page_index, page) in pages.iter().enumerate() {
        let Some(range) = page.readback_range.clone().filter(|_| mapped[page_index]) else {
            continue;
        };
        let start = range.start as usize;
        match page.readback.slice(range).get_mapped_range() {
            Ok(bytes) => {
                let mapped = MappedPage {
                    bytes: &bytes,
                    start,
                    stride: padded_stride(page.width, 4),
                };
                match inspect.as_mut() {
                    Some(inspect) => lend_page(&mapped, page_index, list, inspect),
                    None => copy_page(&mapped, page_index, list),
                }
            }
            Err(e) => {
                copy_error.get_or_insert((page_index, e.to_string()));
            }
        }
        page.readback.unmap();
    }
    copy_error
}

/// The mapped part of a page's read-back buffer: `bytes` from byte `start`
/// of the buffer, whose rows are `stride` bytes apart.
struct MappedPage<'a> {
    bytes: &'a [u8],
    start: usize,
    stride: usize,
}

impl MappedPage<'_> {
    /// The bytes of page row `row` from column `u0`, `width` pixels.
    fn row(&self, row: u32, u0: u32, width: u32) -> &[u8] {
        let at = row as usize * self.stride + 4 * u0 as usize - self.start;
        &self.bytes[at..at + 4 * width as usize]
    }
}

/// Lends each fully read view of the page its rows of the mapped page
/// (rows the page's padded stride apart); views read in a window or not
/// at all are not lent.
fn lend_page(page: &MappedPage<'_>, page_index: usize, list: &[View], inspect: &mut Inspect<'_>) {
    for (i, view) in list.iter().enumerate() {
        if view.page != page_index || view.readout != Readout::Full {
            continue;
        }
        let (w, h) = (view.camera.width, view.camera.height);
        let start = view.row as usize * page.stride - page.start;
        let end = start + (h as usize - 1) * page.stride + 4 * w as usize;
        let view = RgbaView::new(w, h, page.stride, &page.bytes[start..end])
            .expect("views have non-zero sizes and whole rows");
        inspect(ViewId(i), view);
    }
}

/// Copies each view's read window out of the mapped page into the same
/// pixels of its frame (a row-by-row memcpy into the frame's own
/// 256-byte-aligned layout); the frame's other pixels are left as they were.
fn copy_page(page: &MappedPage<'_>, page_index: usize, list: &mut [View]) {
    for view in list.iter_mut().filter(|v| v.page == page_index) {
        let Some(window) = view.read_window() else {
            continue;
        };
        let frame_stride = view.frame.stride_bytes();
        let data = view.frame.data_mut();
        for r in window.v0..window.v0 + window.height {
            let at = r as usize * frame_stride + 4 * window.u0 as usize;
            data[at..at + 4 * window.width as usize].copy_from_slice(page.row(
                view.row + r,
                window.u0,
                window.width,
            ));
        }
    }
}

/// The error for a page that could not be read back, naming its views.
pub(super) fn page_error(views: &Views, page: usize, detail: String) -> RenderError {
    let names: Vec<&str> = views
        .views
        .iter()
        .filter(|v| v.page == page)
        .map(|v| v.name.as_str())
        .collect();
    RenderError::ReadBack {
        view: names.join(", "),
        detail,
    }
}
