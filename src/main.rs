#[allow(unsafe_code)]
fn main() -> std::process::ExitCode {
    // Mesa's device-select Vulkan layer connects to a Wayland/X display to order the GPUs and,
    // on a headless machine, prints "error: XDG_RUNTIME_DIR is invalid ..." for nothing. fsp
    // picks its adapter itself (WGPU_BACKEND, WGPU_ADAPTER_NAME), so the layer is switched off
    // unless the user set it. Safe here: no other thread exists yet.
    if std::env::var_os("NODEVICE_SELECT").is_none() {
        unsafe { std::env::set_var("NODEVICE_SELECT", "1") };
    }
    fsp_cli::run(std::env::args_os())
}
