//! Bind-group layouts whose binding numbers come from the order of their entries.
//!
//! A [`LayoutBuilder`] lists a layout's entries in binding order: each entry takes the next
//! binding number, so the numbers are written nowhere. The [`BindLayout`] it builds knows
//! how many resources a bind group of it takes (`N`, checked when the layout is built) and
//! which kind each must be, and [`BindLayout::bind`] pairs the resources given in the same
//! order with those numbers: a layout and its bind groups cannot disagree in numbering, and
//! giving the wrong number of resources does not compile.

use crate::context::GpuContext;
use crate::error::GpuError;
use std::num::NonZeroU64;

/// What a layout entry binds, and so what a bind group must give at its place.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ResourceKind {
    /// A buffer (uniform or storage).
    Buffer,
    /// A texture view (sampled or storage).
    Texture,
    /// A sampler.
    Sampler,
}

impl ResourceKind {
    /// The kind of resource a binding of type `ty` takes.
    fn of(ty: &wgpu::BindingType) -> ResourceKind {
        match ty {
            wgpu::BindingType::Buffer { .. } => ResourceKind::Buffer,
            wgpu::BindingType::Sampler(_) => ResourceKind::Sampler,
            _ => ResourceKind::Texture,
        }
    }

    /// The kind of `resource`, `None` for the kinds no layout here declares (arrays,
    /// acceleration structures, external textures).
    fn of_resource(resource: &wgpu::BindingResource<'_>) -> Option<ResourceKind> {
        match resource {
            wgpu::BindingResource::Buffer(_) => Some(ResourceKind::Buffer),
            wgpu::BindingResource::TextureView(_) => Some(ResourceKind::Texture),
            wgpu::BindingResource::Sampler(_) => Some(ResourceKind::Sampler),
            _ => None,
        }
    }
}

/// The entries of one bind-group layout, in binding order (module docs).
///
/// Entries are visible to the stages last given to [`LayoutBuilder::new`] or
/// [`LayoutBuilder::visible`].
#[derive(Clone, Debug)]
pub struct LayoutBuilder {
    label: String,
    visibility: wgpu::ShaderStages,
    entries: Vec<wgpu::BindGroupLayoutEntry>,
    next: u32,
}

impl LayoutBuilder {
    /// An empty layout labelled `label` whose entries are visible to `visibility`.
    pub fn new(label: impl Into<String>, visibility: wgpu::ShaderStages) -> LayoutBuilder {
        LayoutBuilder {
            label: label.into(),
            visibility,
            entries: Vec::new(),
            next: 0,
        }
    }

    /// The following entries are visible to `visibility`.
    pub fn visible(mut self, visibility: wgpu::ShaderStages) -> LayoutBuilder {
        self.visibility = visibility;
        self
    }

    /// Appends an entry of type `ty` at the next binding number.
    pub fn entry(mut self, ty: wgpu::BindingType) -> LayoutBuilder {
        self.entries.push(wgpu::BindGroupLayoutEntry {
            binding: self.next,
            visibility: self.visibility,
            ty,
            count: None,
        });
        self.next += 1;
        self
    }

    /// Leaves the next `count` binding numbers out: those another entry point of the same
    /// shader binds in a layout of its own.
    pub fn skip(mut self, count: u32) -> LayoutBuilder {
        self.next += count;
        self
    }

    /// A uniform buffer holding one `T`, the `#[repr(C)]` twin of the WGSL struct (its size
    /// is the binding's minimum).
    pub fn uniform<T: bytemuck::Pod>(self) -> LayoutBuilder {
        self.buffer_entry::<T>(false)
    }

    /// A uniform buffer holding one `T` at a dynamic offset (a [`super::UniformArray`]).
    pub fn dynamic_uniform<T: bytemuck::Pod>(self) -> LayoutBuilder {
        self.buffer_entry::<T>(true)
    }

    fn buffer_entry<T: bytemuck::Pod>(self, has_dynamic_offset: bool) -> LayoutBuilder {
        self.entry(wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset,
            min_binding_size: NonZeroU64::new(std::mem::size_of::<T>() as u64),
        })
    }

    /// A storage buffer the shader only reads.
    pub fn storage(self) -> LayoutBuilder {
        self.storage_buffer(true)
    }

    /// A storage buffer the shader writes.
    pub fn storage_mut(self) -> LayoutBuilder {
        self.storage_buffer(false)
    }

    fn storage_buffer(self, read_only: bool) -> LayoutBuilder {
        self.entry(wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        })
    }

    /// A single-sample float texture of `dimension`, `filterable` or not.
    pub fn float_texture(
        self,
        dimension: wgpu::TextureViewDimension,
        filterable: bool,
    ) -> LayoutBuilder {
        self.texture(wgpu::TextureSampleType::Float { filterable }, dimension)
    }

    /// A single-sample depth texture of `dimension`.
    pub fn depth_texture(self, dimension: wgpu::TextureViewDimension) -> LayoutBuilder {
        self.texture(wgpu::TextureSampleType::Depth, dimension)
    }

    fn texture(
        self,
        sample_type: wgpu::TextureSampleType,
        view_dimension: wgpu::TextureViewDimension,
    ) -> LayoutBuilder {
        self.entry(wgpu::BindingType::Texture {
            sample_type,
            view_dimension,
            multisampled: false,
        })
    }

    /// A write-only storage texture of `format` and `dimension`.
    pub fn storage_texture(
        self,
        format: wgpu::TextureFormat,
        dimension: wgpu::TextureViewDimension,
    ) -> LayoutBuilder {
        self.entry(wgpu::BindingType::StorageTexture {
            access: wgpu::StorageTextureAccess::WriteOnly,
            format,
            view_dimension: dimension,
        })
    }

    /// A sampler of type `ty`.
    pub fn sampler(self, ty: wgpu::SamplerBindingType) -> LayoutBuilder {
        self.entry(wgpu::BindingType::Sampler(ty))
    }

    /// The entries so far, with their binding numbers.
    pub fn entries(&self) -> &[wgpu::BindGroupLayoutEntry] {
        &self.entries
    }

    /// Creates the layout (labelled "`label` bind group layout") inside the context's error
    /// scopes. `N` is the number of entries, the resources each of its bind groups takes;
    /// another count is a [`GpuError::BindGroupMismatch`].
    pub fn build<const N: usize>(self, ctx: &GpuContext) -> Result<BindLayout<N>, GpuError> {
        let label = format!("{} bind group layout", self.label);
        if self.entries.len() != N {
            return Err(GpuError::BindGroupMismatch {
                what: label,
                reason: format!(
                    "{} entries, but its bind groups were declared with {N} resources",
                    self.entries.len()
                ),
            });
        }
        let layout = ctx.checked(&label, 0, || {
            ctx.device
                .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                    label: Some(&label),
                    entries: &self.entries,
                })
        })?;
        let slots = std::array::from_fn(|i| {
            let e = &self.entries[i];
            (e.binding, ResourceKind::of(&e.ty))
        });
        Ok(BindLayout { layout, slots })
    }
}

/// A bind-group layout of `N` entries with their binding numbers and kinds
/// ([`LayoutBuilder::build`]).
#[derive(Debug)]
pub struct BindLayout<const N: usize> {
    layout: wgpu::BindGroupLayout,
    /// Binding number and kind of each entry, in order.
    slots: [(u32, ResourceKind); N],
}

impl<const N: usize> BindLayout<N> {
    /// The wgpu layout, for pipeline layouts.
    pub fn layout(&self) -> &wgpu::BindGroupLayout {
        &self.layout
    }

    /// `resources` paired with the layout's binding numbers, in the order of its entries
    /// (for a bind group made outside [`BindLayout::bind`]).
    pub fn entries<'a>(
        &self,
        resources: [wgpu::BindingResource<'a>; N],
    ) -> Vec<wgpu::BindGroupEntry<'a>> {
        self.slots
            .iter()
            .zip(resources)
            .map(|(&(binding, _), resource)| wgpu::BindGroupEntry { binding, resource })
            .collect()
    }

    /// A bind group of `resources` (in the order of the layout's entries) labelled `label`,
    /// created inside the context's error scopes.
    ///
    /// Errors: [`GpuError::BindGroupMismatch`] naming `label` where a resource is not of the
    /// kind its entry binds; [`GpuError::Wgpu`] where wgpu refuses the bind group.
    pub fn bind(
        &self,
        ctx: &GpuContext,
        label: &str,
        resources: [wgpu::BindingResource<'_>; N],
    ) -> Result<wgpu::BindGroup, GpuError> {
        let kinds = resources.each_ref().map(ResourceKind::of_resource);
        check_kinds(&self.slots, &kinds).map_err(|reason| GpuError::BindGroupMismatch {
            what: label.to_string(),
            reason,
        })?;
        let entries = self.entries(resources);
        ctx.checked(label, 0, || {
            ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(label),
                layout: &self.layout,
                entries: &entries,
            })
        })
    }
}

/// Checks that the resource kinds `given` (`None`: a kind no layout declares) are those of
/// `slots`, entry by entry, naming the first binding that differs.
fn check_kinds(
    slots: &[(u32, ResourceKind)],
    given: &[Option<ResourceKind>],
) -> Result<(), String> {
    if slots.len() != given.len() {
        return Err(format!(
            "{} resources for {} entries",
            given.len(),
            slots.len()
        ));
    }
    for (&(binding, wanted), &got) in slots.iter().zip(given) {
        if got != Some(wanted) {
            return Err(format!(
                "binding {binding} takes a {wanted:?} but was given {}",
                got.map_or("a resource of another kind".to_string(), |k| format!(
                    "a {k:?}"
                ))
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use wgpu::ShaderStages as S;

    #[repr(C)]
    #[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
    struct Params {
        a: [f32; 4],
        b: [u32; 2],
        _pad: [u32; 2],
    }

    /// Binding numbers follow the order of the entries; `skip` leaves numbers out.
    #[test]
    fn bindings_are_numbered_by_position() {
        let b = LayoutBuilder::new("test", S::COMPUTE)
            .uniform::<Params>()
            .storage_texture(
                wgpu::TextureFormat::Rgba16Float,
                wgpu::TextureViewDimension::D2Array,
            )
            .skip(3)
            .float_texture(wgpu::TextureViewDimension::D2Array, false)
            .visible(S::FRAGMENT)
            .storage()
            .storage_mut();
        let numbers: Vec<u32> = b.entries().iter().map(|e| e.binding).collect();
        assert_eq!(numbers, [0, 1, 5, 6, 7]);
        let stages: Vec<S> = b.entries().iter().map(|e| e.visibility).collect();
        assert_eq!(
            stages,
            [S::COMPUTE, S::COMPUTE, S::COMPUTE, S::FRAGMENT, S::FRAGMENT]
        );
        assert!(b.entries().iter().all(|e| e.count.is_none()));
    }

    /// A uniform's minimum binding size is its Rust twin's size; dynamic offsets only where
    /// asked for.
    #[test]
    fn uniforms_are_sized_by_their_type() {
        let b = LayoutBuilder::new("test", S::VERTEX_FRAGMENT)
            .uniform::<Params>()
            .dynamic_uniform::<[u32; 4]>()
            .storage_mut();
        let buffer = |i: usize| match b.entries()[i].ty {
            wgpu::BindingType::Buffer {
                ty,
                has_dynamic_offset,
                min_binding_size,
            } => (
                ty,
                has_dynamic_offset,
                min_binding_size.map(NonZeroU64::get),
            ),
            other => panic!("entry {i} is {other:?}"),
        };
        assert_eq!(
            buffer(0),
            (wgpu::BufferBindingType::Uniform, false, Some(32))
        );
        assert_eq!(
            buffer(1),
            (wgpu::BufferBindingType::Uniform, true, Some(16))
        );
        assert_eq!(
            buffer(2),
            (
                wgpu::BufferBindingType::Storage { read_only: false },
                false,
                None
            )
        );
    }

    /// Resources are checked against the kinds of the entries, in order.
    #[test]
    fn resource_kinds_must_match_the_entries() {
        use ResourceKind::*;
        let slots = [(0, Buffer), (1, Sampler), (4, Texture)];
        assert!(check_kinds(&slots, &[Some(Buffer), Some(Sampler), Some(Texture)]).is_ok());
        let e = check_kinds(&slots, &[Some(Buffer), Some(Texture), Some(Texture)]).unwrap_err();
        assert!(e.contains("binding 1 takes a Sampler"), "{e}");
        let e = check_kinds(&slots, &[Some(Buffer), Some(Sampler), None]).unwrap_err();
        assert!(e.contains("binding 4"), "{e}");
        assert!(e.contains("another kind"), "{e}");
        let e = check_kinds(&slots, &[Some(Buffer)]).unwrap_err();
        assert!(e.contains("1 resources for 3 entries"), "{e}");
    }
}
