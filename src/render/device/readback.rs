//! The read-back stage: map every page's read-back buffer, wait for the
//! GPU and the map callbacks, then copy each view's rows out of its page
//! into its frame (or lend them, in place, to an inspector).

use std::sync::mpsc;

use super::super::target::{GpuTarget, View, padded_stride};
use super::super::{RenderError, ViewId, Views};
use super::{GPU_TIMEOUT, Inspect, Renderer};
use crate::image::RgbaView;

/// The map callbacks' reports: page index and outcome.
pub(super) type MapReports = mpsc::Receiver<(usize, Result<(), wgpu::BufferAsyncError>)>;

/// A page that could not be read back, and why.
pub(super) type PageFailure = (usize, String);

/// Asks for every page's read-back buffer to be mapped for reading once the
/// submitted work is done; each callback reports on the returned channel.
pub(super) fn map_pages(pages: &[GpuTarget]) -> MapReports {
    let (sender, receiver) = mpsc::channel();
    for (i, page) in pages.iter().enumerate() {
        let sender = sender.clone();
        page.readback
            .slice(..)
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
        pages: usize,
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
        let mut mapped = vec![false; pages];
        let mut failure = None;
        for _ in 0..pages {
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
        if !mapped[page_index] {
            continue;
        }
        match page.readback.slice(..).get_mapped_range() {
            Ok(range) => match inspect.as_mut() {
                Some(inspect) => lend_page(&range, page, page_index, list, inspect),
                None => copy_page(&range, page, page_index, list),
            },
            Err(e) => {
                copy_error.get_or_insert((page_index, e.to_string()));
            }
        }
        page.readback.unmap();
    }
    copy_error
}

/// Lends each view of the page its rows of the mapped `range` (rows the
/// page's padded stride apart).
fn lend_page(
    range: &[u8],
    page: &GpuTarget,
    page_index: usize,
    list: &[View],
    inspect: &mut Inspect<'_>,
) {
    let page_stride = padded_stride(page.width, 4);
    for (i, view) in list.iter().enumerate() {
        if view.page != page_index {
            continue;
        }
        let (w, h) = (view.camera.width, view.camera.height);
        let start = view.row as usize * page_stride;
        let end = start + h as usize * page_stride;
        let view = RgbaView::new(w, h, page_stride, &range[start..end])
            .expect("views have non-zero sizes and whole padded rows");
        inspect(ViewId(i), view);
    }
}

/// Copies each view's rows out of the mapped `range` of its page (a
/// row-by-row memcpy into the frame's own 256-byte-aligned layout).
fn copy_page(range: &[u8], page: &GpuTarget, page_index: usize, list: &mut [View]) {
    let page_stride = padded_stride(page.width, 4);
    for view in list.iter_mut().filter(|v| v.page == page_index) {
        let frame_stride = view.frame.stride_bytes();
        let row_bytes = 4 * view.camera.width as usize;
        let data = view.frame.data_mut();
        for r in 0..view.camera.height as usize {
            let src = (view.row as usize + r) * page_stride;
            data[r * frame_stride..r * frame_stride + row_bytes]
                .copy_from_slice(&range[src..src + row_bytes]);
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
