//! The crate's typed error.

/// Everything that can go wrong in fsp-render. Validation and shader errors from wgpu are caught
/// in error scopes and returned here instead of panicking.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No wgpu adapter matched the request.
    #[error(
        "no GPU adapter found ({detail}); on Debian/Ubuntu install the Vulkan CPU driver with \
         `apt-get install mesa-vulkan-drivers libvulkan1` and set `WGPU_BACKEND=vulkan`"
    )]
    NoAdapter {
        /// What was asked for (backends, adapter name, CPU preference).
        detail: String,
    },
    /// The adapter refused to create a device.
    #[error("could not create a wgpu device: {0}")]
    RequestDevice(#[from] wgpu::RequestDeviceError),
    /// A shader failed to compile or a pipeline failed validation.
    #[error("shader or pipeline `{label}` failed validation: {message}")]
    Shader {
        /// Which shader or pipeline.
        label: &'static str,
        /// wgpu's message.
        message: String,
    },
    /// A wgpu validation or out-of-memory error while encoding or submitting work.
    #[error("wgpu error during {operation}: {message}")]
    Gpu {
        /// What was being done.
        operation: &'static str,
        /// wgpu's message.
        message: String,
    },
    /// Mapping a readback buffer failed.
    #[error("reading results back from the GPU failed: {0}")]
    Readback(String),
    /// An input did not have the required size or range.
    #[error("invalid input `{what}`: required {required}, got {actual}")]
    InvalidInput {
        /// Which input.
        what: &'static str,
        /// What was required.
        required: String,
        /// What was passed.
        actual: String,
    },
    /// A reduction needs a video frame; call `set_frame` first.
    #[error("no video frame uploaded: call GpuRenderer::set_frame before reducing")]
    NoFrame,
}

impl RenderError {
    pub(crate) fn invalid(
        what: &'static str,
        required: impl ToString,
        actual: impl ToString,
    ) -> Self {
        RenderError::InvalidInput {
            what,
            required: required.to_string(),
            actual: actual.to_string(),
        }
    }
}

/// Result alias for this crate.
pub type Result<T, E = RenderError> = std::result::Result<T, E>;
