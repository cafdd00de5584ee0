//! Headless device setup: one [`GpuContext`] holds the wgpu instance, the chosen adapter, its
//! device and queue, and an [`AdapterReport`] of what the project relies on.
//!
//! Adapter choice (docs/design.md, "Testing without a GPU"): among the adapters of the requested
//! backends, a discrete GPU wins over an integrated one, then a virtual one, then any other,
//! and a software rasteriser (Mesa's lavapipe on Vulkan, llvmpipe on GL) comes last; at equal
//! type, Vulkan/Metal/DX12 win over GL. So the same code runs on a workstation GPU and on a CI
//! machine that only has `mesa-vulkan-drivers`.
//!
//! The device is opened with the adapter's own limits (large texture arrays, large buffers:
//! a PEM set is one texture of 6·N layers) and with the optional features the passes use
//! where the adapter has them: timestamp queries for pass timing,
//! `FLOAT32_FILTERABLE` for trilinear sampling of `Rgba32Float` PEMs and
//! `TEXTURE_ADAPTER_SPECIFIC_FORMAT_FEATURES` for the multisample counts and formats the
//! adapter has beyond WebGPU's guarantees (render::shade::frame_color_format).

use crate::error::GpuError;
use serde::Serialize;
use std::fmt;
use std::str::FromStr;

/// Which wgpu backends to look at (`--backend vulkan|gl|any`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendChoice {
    /// Every native backend: Vulkan, Metal, DX12, then GL.
    #[default]
    Any,
    /// Vulkan only (a GPU driver, or lavapipe).
    Vulkan,
    /// OpenGL (ES) through EGL only (a GPU driver, or llvmpipe).
    Gl,
}

impl BackendChoice {
    /// The wgpu backend set this choice enumerates.
    pub fn backends(self) -> wgpu::Backends {
        match self {
            BackendChoice::Any => wgpu::Backends::PRIMARY | wgpu::Backends::GL,
            BackendChoice::Vulkan => wgpu::Backends::VULKAN,
            BackendChoice::Gl => wgpu::Backends::GL,
        }
    }

    /// The flag value: `any`, `vulkan` or `gl`.
    pub fn as_str(self) -> &'static str {
        match self {
            BackendChoice::Any => "any",
            BackendChoice::Vulkan => "vulkan",
            BackendChoice::Gl => "gl",
        }
    }
}

impl fmt::Display for BackendChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for BackendChoice {
    type Err = GpuError;

    /// Parses `vulkan`, `gl` or `any` (case-insensitive); anything else is
    /// [`GpuError::UnknownBackend`].
    fn from_str(s: &str) -> Result<Self, GpuError> {
        match s.to_ascii_lowercase().as_str() {
            "any" => Ok(BackendChoice::Any),
            "vulkan" | "vk" => Ok(BackendChoice::Vulkan),
            "gl" | "gles" | "opengl" => Ok(BackendChoice::Gl),
            _ => Err(GpuError::UnknownBackend {
                value: s.to_string(),
            }),
        }
    }
}

/// Options of [`GpuContext::new`].
#[derive(Clone, Debug, Default)]
pub struct ContextOptions {
    /// Backends to choose from (`--backend`).
    pub backend: BackendChoice,
}

/// What the project needs to know about the adapter and device, as `pemlight info` prints it.
///
/// The limits are those the device was opened with (the adapter's own), restricted to the
/// ones the passes rely on.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AdapterReport {
    /// Adapter name as the driver reports it.
    pub name: String,
    /// wgpu backend (`vulkan`, `gl`, …).
    pub backend: String,
    /// Discrete, integrated, virtual, CPU or other.
    pub device_type: String,
    /// Driver name.
    pub driver: String,
    /// Driver version / build information.
    pub driver_info: String,
    /// Layers of one 2-D array texture: a PEM set of N lights needs 6·N.
    pub max_texture_array_layers: u32,
    /// Largest width/height of a 2-D texture: bounds the cube face size.
    pub max_texture_dimension_2d: u32,
    /// Largest storage-buffer binding in bytes.
    pub max_storage_buffer_binding_size: u64,
    /// Largest buffer in bytes; on Vulkan also bounded by the largest single allocation.
    pub max_buffer_size: u64,
    /// Largest uniform-buffer binding in bytes.
    pub max_uniform_buffer_binding_size: u64,
    /// Workgroup (shared) memory per workgroup in bytes.
    pub max_compute_workgroup_storage_size: u32,
    /// Invocations per compute workgroup.
    pub max_compute_invocations_per_workgroup: u32,
    /// Workgroups per dispatch dimension (the PEM passes dispatch 6·N layers along z).
    pub max_compute_workgroups_per_dimension: u32,
    /// `TIMESTAMP_QUERY`: timestamps at pass boundaries.
    pub timestamp_query: bool,
    /// `TIMESTAMP_QUERY_INSIDE_ENCODERS`: timestamps between passes.
    pub timestamp_query_inside_encoders: bool,
    /// `TIMESTAMP_QUERY_INSIDE_PASSES`: timestamps inside passes.
    pub timestamp_query_inside_passes: bool,
    /// Nanoseconds per timestamp tick (0 without timestamp queries).
    pub timestamp_period_ns: f32,
    /// `FLOAT32_FILTERABLE`: trilinear sampling of `Rgba32Float` textures.
    pub float32_filterable: bool,
    /// Cube-array texture views (needed to sample a PEM set).
    pub cube_array_textures: bool,
}

impl AdapterReport {
    /// The report of `adapter` opened as `device` (whose features and limits are used).
    pub fn new(adapter: &wgpu::Adapter, device: &wgpu::Device, queue: &wgpu::Queue) -> Self {
        let info = adapter.get_info();
        let limits = device.limits();
        let features = device.features();
        let timestamp_query = features.contains(wgpu::Features::TIMESTAMP_QUERY);
        AdapterReport {
            name: info.name,
            backend: info.backend.to_str().to_string(),
            device_type: device_type_name(info.device_type).to_string(),
            driver: info.driver,
            driver_info: info.driver_info,
            max_texture_array_layers: limits.max_texture_array_layers,
            max_texture_dimension_2d: limits.max_texture_dimension_2d,
            max_storage_buffer_binding_size: limits.max_storage_buffer_binding_size,
            max_buffer_size: limits.max_buffer_size,
            max_uniform_buffer_binding_size: limits.max_uniform_buffer_binding_size,
            max_compute_workgroup_storage_size: limits.max_compute_workgroup_storage_size,
            max_compute_invocations_per_workgroup: limits.max_compute_invocations_per_workgroup,
            max_compute_workgroups_per_dimension: limits.max_compute_workgroups_per_dimension,
            timestamp_query,
            timestamp_query_inside_encoders: features
                .contains(wgpu::Features::TIMESTAMP_QUERY_INSIDE_ENCODERS),
            timestamp_query_inside_passes: features
                .contains(wgpu::Features::TIMESTAMP_QUERY_INSIDE_PASSES),
            timestamp_period_ns: if timestamp_query {
                queue.get_timestamp_period()
            } else {
                0.0
            },
            float32_filterable: features.contains(wgpu::Features::FLOAT32_FILTERABLE),
            cube_array_textures: adapter
                .get_downlevel_capabilities()
                .flags
                .contains(wgpu::DownlevelFlags::CUBE_ARRAY_TEXTURES),
        }
    }

    /// `true` for a software rasteriser (lavapipe, llvmpipe, SwiftShader).
    pub fn is_software(&self) -> bool {
        self.device_type == device_type_name(wgpu::DeviceType::Cpu)
    }
}

/// Lower-case name of a device type, as the report prints it.
fn device_type_name(t: wgpu::DeviceType) -> &'static str {
    match t {
        wgpu::DeviceType::DiscreteGpu => "discrete GPU",
        wgpu::DeviceType::IntegratedGpu => "integrated GPU",
        wgpu::DeviceType::VirtualGpu => "virtual GPU",
        wgpu::DeviceType::Cpu => "CPU (software)",
        wgpu::DeviceType::Other => "other",
    }
}

/// Formats a byte count exactly and in binary units: `2147483647 (2.00 GiB)`.
fn bytes(n: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = n as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{n} B")
    } else {
        format!("{n} ({v:.2} {})", UNITS[u])
    }
}

fn yes_no(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "no"
    }
}

impl fmt::Display for AdapterReport {
    /// An aligned two-column table, one property a line.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let timestamps = if self.timestamp_query {
            let mut s = format!("yes ({} ns/tick", self.timestamp_period_ns);
            if self.timestamp_query_inside_encoders {
                s.push_str(", inside encoders");
            }
            if self.timestamp_query_inside_passes {
                s.push_str(", inside passes");
            }
            s.push(')');
            s
        } else {
            "no".to_string()
        };
        let rows: [(&str, String); 17] = [
            ("adapter", self.name.clone()),
            ("backend", self.backend.clone()),
            ("device type", self.device_type.clone()),
            ("driver", self.driver.clone()),
            ("driver info", self.driver_info.clone()),
            (
                "max_texture_array_layers",
                format!(
                    "{} (at most {} PEMs)",
                    self.max_texture_array_layers,
                    self.max_texture_array_layers / 6
                ),
            ),
            (
                "max_texture_dimension_2d",
                self.max_texture_dimension_2d.to_string(),
            ),
            (
                "max_storage_buffer_binding_size",
                bytes(self.max_storage_buffer_binding_size),
            ),
            ("max_buffer_size", bytes(self.max_buffer_size)),
            (
                "max_uniform_buffer_binding_size",
                bytes(self.max_uniform_buffer_binding_size),
            ),
            (
                "max_compute_workgroup_storage_size",
                bytes(self.max_compute_workgroup_storage_size as u64),
            ),
            (
                "max_compute_invocations_per_workgroup",
                self.max_compute_invocations_per_workgroup.to_string(),
            ),
            (
                "max_compute_workgroups_per_dimension",
                self.max_compute_workgroups_per_dimension.to_string(),
            ),
            ("timestamp queries", timestamps),
            ("float32 filterable", yes_no(self.float32_filterable).into()),
            (
                "cube array textures",
                yes_no(self.cube_array_textures).into(),
            ),
            ("software rasteriser", yes_no(self.is_software()).into()),
        ];
        let width = rows.iter().map(|(k, _)| k.len()).max().unwrap_or(0);
        for (key, value) in rows {
            writeln!(f, "{key:<width$}  {value}")?;
        }
        Ok(())
    }
}

/// The wgpu objects every pass needs, opened once per process.
pub struct GpuContext {
    /// The wgpu instance the adapter came from.
    pub instance: wgpu::Instance,
    /// The chosen adapter.
    pub adapter: wgpu::Adapter,
    /// The logical device, opened with the adapter's limits.
    pub device: wgpu::Device,
    /// The device's queue.
    pub queue: wgpu::Queue,
    /// What was chosen and what it can do.
    pub info: AdapterReport,
    /// The buffers [`GpuContext::upload`] keeps between uploads.
    pub(crate) uploads: std::sync::Mutex<crate::plumbing::upload::Uploads>,
}

impl fmt::Debug for GpuContext {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("GpuContext")
            .field("adapter", &self.info.name)
            .field("backend", &self.info.backend)
            .finish_non_exhaustive()
    }
}

/// Features requested when the adapter has them (never required).
pub fn optional_features() -> wgpu::Features {
    wgpu::Features::TIMESTAMP_QUERY
        | wgpu::Features::TIMESTAMP_QUERY_INSIDE_ENCODERS
        | wgpu::Features::TIMESTAMP_QUERY_INSIDE_PASSES
        | wgpu::Features::FLOAT32_FILTERABLE
        // Multisample counts and formats beyond WebGPU's guaranteed 4× Rgba16Float
        // (`--msaa 2|8`, 4× Rgba32Float), where the adapter has them.
        | wgpu::Features::TEXTURE_ADAPTER_SPECIFIC_FORMAT_FEATURES
}

/// Preference rank of an adapter (lower is better): device type first (hardware before
/// software), then backend (native before GL).
fn adapter_rank(info: &wgpu::AdapterInfo) -> (u8, u8) {
    let kind = match info.device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    };
    let backend = match info.backend {
        wgpu::Backend::Vulkan | wgpu::Backend::Metal | wgpu::Backend::Dx12 => 0,
        wgpu::Backend::Gl => 1,
        _ => 2,
    };
    (kind, backend)
}

impl GpuContext {
    /// Opens the best adapter of `options.backend` headless (see the module docs for the
    /// order) with its own limits and the [`optional_features`] it has.
    ///
    /// Errors: [`GpuError::NoAdapter`] (with the Debian install hint) when no adapter of those
    /// backends exists, [`GpuError::RequestDevice`] when the chosen one refuses a device.
    pub fn new(options: &ContextOptions) -> Result<GpuContext, GpuError> {
        pollster::block_on(Self::new_async(options))
    }

    async fn new_async(options: &ContextOptions) -> Result<GpuContext, GpuError> {
        let backends = options.backend.backends();
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = backends;
        desc.flags = wgpu::InstanceFlags::from_build_config().with_env();
        // Resource creation beyond 95 % of the driver's memory budget becomes an
        // out-of-memory error (reported as GpuError::OutOfMemory) instead of a lost device.
        desc.memory_budget_thresholds = wgpu::MemoryBudgetThresholds {
            for_resource_creation: Some(95),
            for_device_loss: None,
        };
        let instance = wgpu::Instance::new(desc);
        let mut adapters = instance.enumerate_adapters(backends).await;
        adapters.sort_by_key(|a| adapter_rank(&a.get_info()));
        let adapter = adapters
            .into_iter()
            .next()
            .ok_or_else(|| GpuError::NoAdapter {
                backend: options.backend.to_string(),
            })?;
        let name = adapter.get_info().name;
        tracing::info!(adapter = %name, backend = ?adapter.get_info().backend, "opening GPU device");
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("pemlight device"),
                required_features: adapter.features() & optional_features(),
                required_limits: adapter.limits(),
                experimental_features: wgpu::ExperimentalFeatures::disabled(),
                memory_hints: wgpu::MemoryHints::Performance,
                trace: wgpu::Trace::Off,
            })
            .await
            .map_err(|source| GpuError::RequestDevice {
                adapter: name.clone(),
                source,
            })?;
        let info = AdapterReport::new(&adapter, &device, &queue);
        Ok(GpuContext {
            instance,
            adapter,
            device,
            queue,
            info,
            uploads: Default::default(),
        })
    }

    /// Blocks until all submitted work is done.
    pub fn wait(&self) -> Result<(), GpuError> {
        self.device.poll(wgpu::PollType::wait_indefinitely())?;
        Ok(())
    }

    /// Runs `create` inside out-of-memory and validation error scopes, so that a failed
    /// allocation or a rejected call comes back as a [`GpuError`] naming `what` (and its
    /// `bytes`) instead of reaching wgpu's uncaptured-error handler, which panics.
    pub fn checked<T>(
        &self,
        what: &str,
        bytes: u64,
        create: impl FnOnce() -> T,
    ) -> Result<T, GpuError> {
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let value = create();
        let validation = pollster::block_on(validation.pop());
        let oom = pollster::block_on(oom.pop());
        if let Some(e) = oom {
            return Err(GpuError::OutOfMemory {
                what: format!("{what}: {e}"),
                bytes,
            });
        }
        if let Some(e) = validation {
            return Err(GpuError::Wgpu {
                what: what.to_string(),
                message: e.to_string(),
            });
        }
        Ok(value)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backend_choice_parses_flag_values() {
        assert_eq!(
            "vulkan".parse::<BackendChoice>().unwrap(),
            BackendChoice::Vulkan
        );
        assert_eq!("GL".parse::<BackendChoice>().unwrap(), BackendChoice::Gl);
        assert_eq!("any".parse::<BackendChoice>().unwrap(), BackendChoice::Any);
        let err = "metal2".parse::<BackendChoice>().unwrap_err();
        assert!(err.to_string().contains("--backend"), "{err}");
        assert!(err.to_string().contains("metal2"), "{err}");
    }

    fn info(device_type: wgpu::DeviceType, backend: wgpu::Backend) -> wgpu::AdapterInfo {
        wgpu::AdapterInfo::new(device_type, backend)
    }

    /// Hardware before software, and Vulkan before GL at equal type.
    #[test]
    fn ranking_prefers_hardware_then_native_backends() {
        use wgpu::{Backend, DeviceType};
        let lavapipe = info(DeviceType::Cpu, Backend::Vulkan);
        let llvmpipe = info(DeviceType::Cpu, Backend::Gl);
        let discrete_gl = info(DeviceType::DiscreteGpu, Backend::Gl);
        let integrated_vk = info(DeviceType::IntegratedGpu, Backend::Vulkan);
        assert!(adapter_rank(&lavapipe) < adapter_rank(&llvmpipe));
        assert!(adapter_rank(&discrete_gl) < adapter_rank(&integrated_vk));
        assert!(adapter_rank(&integrated_vk) < adapter_rank(&lavapipe));
    }

    #[test]
    fn no_adapter_message_says_how_to_install_one() {
        let msg = GpuError::NoAdapter {
            backend: "vulkan".into(),
        }
        .to_string();
        assert!(
            msg.contains("sudo apt-get install mesa-vulkan-drivers libvulkan1"),
            "{msg}"
        );
        assert!(msg.contains("--backend vulkan"), "{msg}");
    }

    #[test]
    fn report_prints_an_aligned_table() {
        let report = AdapterReport {
            name: "test adapter".into(),
            backend: "vulkan".into(),
            device_type: device_type_name(wgpu::DeviceType::Cpu).into(),
            driver: "drv".into(),
            driver_info: "1.0".into(),
            max_texture_array_layers: 2048,
            max_texture_dimension_2d: 16384,
            max_storage_buffer_binding_size: 1 << 30,
            max_buffer_size: 1 << 31,
            max_uniform_buffer_binding_size: 65536,
            max_compute_workgroup_storage_size: 32768,
            max_compute_invocations_per_workgroup: 1024,
            max_compute_workgroups_per_dimension: 65535,
            timestamp_query: true,
            timestamp_query_inside_encoders: true,
            timestamp_query_inside_passes: false,
            timestamp_period_ns: 1.0,
            float32_filterable: false,
            cube_array_textures: true,
        };
        let text = report.to_string();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 17);
        // Every value starts in the same column: after the longest key and two spaces.
        let key_width = "max_compute_invocations_per_workgroup".len();
        for line in &lines {
            assert_eq!(&line[key_width..key_width + 2], "  ", "{line:?}");
            assert_ne!(&line[key_width + 2..key_width + 3], " ", "{line:?}");
        }
        assert!(text.contains("2048 (at most 341 PEMs)"), "{text}");
        assert!(text.contains("2147483648 (2.00 GiB)"), "{text}");
        assert!(text.contains("software rasteriser"), "{text}");
        assert!(report.is_software());
    }
}
