//! The first stage, once per [`super::Renderer`]: the wgpu instance, the
//! adapter, the MSAA sample count it can do, the device and its queue.

use std::sync::Arc;

use super::super::error::INSTALL_HINT;
use super::super::target::DEPTH_FORMAT;
use super::super::{COLOR_FORMAT, RenderError};

/// The instance on `backends` (`None`: `WGPU_BACKEND`, else every backend
/// compiled in) and its adapter; no adapter is a [`RenderError::NoAdapter`]
/// that says what to install.
pub(super) fn request_adapter(
    backends: Option<wgpu::Backends>,
) -> Result<(wgpu::Instance, wgpu::Adapter), RenderError> {
    let mut descriptor = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    if let Some(backends) = backends {
        descriptor.backends = backends;
    }
    let backends = descriptor.backends;
    let instance = wgpu::Instance::new(descriptor);
    let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::from_env().unwrap_or_default(),
        force_fallback_adapter: false,
        compatible_surface: None,
        apply_limit_buckets: false,
    }))
    .map_err(|e| RenderError::NoAdapter {
        backends: format!("{backends:?}"),
        env: std::env::var("WGPU_BACKEND").ok(),
        detail: e.to_string(),
        hint: INSTALL_HINT,
    })?;
    Ok((instance, adapter))
}

/// Logs which adapter renders (name, backend, type, driver).
pub(super) fn log_adapter(info: &wgpu::AdapterInfo) {
    log::info!(
        "render adapter: {} ({:?}, {:?}, driver {} {})",
        info.name,
        info.backend,
        info.device_type,
        info.driver,
        info.driver_info
    );
}

/// `requested` samples per pixel if the adapter can multisample (and
/// resolve) the colour format and multisample the depth format with that
/// many, else 1 (with a warning).
pub(super) fn supported_sample_count(
    adapter: &wgpu::Adapter,
    info: &wgpu::AdapterInfo,
    requested: u32,
) -> u32 {
    if requested <= 1 {
        return 1;
    }
    let color = adapter.get_texture_format_features(COLOR_FORMAT);
    let depth = adapter.get_texture_format_features(DEPTH_FORMAT);
    let n = requested;
    if color.flags.sample_count_supported(n)
        && color
            .flags
            .contains(wgpu::TextureFormatFeatureFlags::MULTISAMPLE_RESOLVE)
        && depth.flags.sample_count_supported(n)
    {
        n
    } else {
        log::warn!(
            "{} cannot do {n}x MSAA for {COLOR_FORMAT:?} + {DEPTH_FORMAT:?}: rendering without anti-aliasing",
            info.name
        );
        1
    }
}

/// The device (with the adapter's full limits) and its queue; wgpu errors
/// outside an error scope are logged instead of panicking.
pub(super) fn request_device(
    adapter: &wgpu::Adapter,
    info: &wgpu::AdapterInfo,
) -> Result<(wgpu::Device, wgpu::Queue), RenderError> {
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("servocell render"),
        required_features: wgpu::Features::empty(),
        required_limits: adapter.limits(),
        experimental_features: wgpu::ExperimentalFeatures::disabled(),
        memory_hints: wgpu::MemoryHints::Performance,
        trace: wgpu::Trace::Off,
    }))
    .map_err(|e| RenderError::RequestDevice {
        adapter: info.name.clone(),
        detail: e.to_string(),
    })?;
    // Errors outside our error scopes would otherwise panic.
    device.on_uncaptured_error(Arc::new(|error| {
        log::error!("uncaptured wgpu error: {error}");
    }));
    Ok((device, queue))
}
