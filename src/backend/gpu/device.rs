//! The device: an adapter chosen once, with the features and limits the kernel needs.

/// An open GPU.
pub struct Gpu {
    pub(super) device: wgpu::Device,
    pub(super) queue: wgpu::Queue,
    pub adapter_name: String,
    pub software: bool,
    pub has_f64: bool,
    pub(super) limits: wgpu::Limits,
    /// Caps the scenarios per batch (tests use it to force several batches).
    pub batch_limit: Option<usize>,
}

/// Opens the first adapter (Vulkan; `WGPU_BACKEND` may narrow it). `allow_software`
/// admits CPU adapters such as Mesa's lavapipe.
pub fn open(allow_software: bool) -> std::result::Result<Gpu, String> {
    let instance =
        wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
    let adapter = adapters
        .into_iter()
        .filter(|a| allow_software || a.get_info().device_type != wgpu::DeviceType::Cpu)
        .max_by_key(|a| match a.get_info().device_type {
            wgpu::DeviceType::DiscreteGpu => 3,
            wgpu::DeviceType::IntegratedGpu => 2,
            wgpu::DeviceType::VirtualGpu => 1,
            _ => 0,
        })
        .ok_or_else(|| "no GPU adapter found (Vulkan)".to_string())?;
    let info = adapter.get_info();
    let has_f64 = adapter.features().contains(wgpu::Features::SHADER_F64);
    let mut features = wgpu::Features::empty();
    if has_f64 {
        features |= wgpu::Features::SHADER_F64;
    }
    let limits = adapter.limits();
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("vbisweep"),
        required_features: features,
        required_limits: limits.clone(),
        ..Default::default()
    }))
    .map_err(|e| format!("{}: {e}", info.name))?;
    Ok(Gpu {
        device,
        queue,
        adapter_name: format!("{} ({:?}, {})", info.name, info.backend, info.driver_info),
        software: info.device_type == wgpu::DeviceType::Cpu,
        has_f64,
        limits,
        batch_limit: None,
    })
}
