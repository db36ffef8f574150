//! Compute device selection (CUDA when libtorch has it, else the CPU) and the process's and
//! threads' CPU settings: libtorch's per-thread OpenMP counts, glibc's allocator.
use tch::Device;

/// The device to train on: `cuda:0` when libtorch was built with CUDA and a GPU is visible.
pub fn best_device() -> Device {
    Device::cuda_if_available()
}

/// A one-line description of the libtorch build and the device, for logs.
pub fn describe() -> String {
    format!(
        "libtorch cuda={} devices={} threads={} -> {:?}",
        tch::Cuda::is_available(),
        tch::Cuda::device_count(),
        tch::get_num_threads(),
        best_device()
    )
}

/// Makes libtorch's CPU ops called from *this* thread run on this thread alone, without
/// touching other threads or oneDNN's caches (unlike `tch::set_num_threads`, which is also the
/// default for threads started later and empties oneDNN's primitive cache). OpenMP's thread
/// count is a per-thread setting, set here through the `omp_set_num_threads` that libtorch
/// loaded. For background threads whose few small ops would otherwise start an OpenMP team
/// that spins on the cores the decode threads need. Returns whether the symbol was found.
pub fn single_threaded_ops_here() -> bool {
    ops_threads_here(1)
}

/// Sets the OpenMP thread count of libtorch's CPU ops called from this thread to `n` (see
/// [`single_threaded_ops_here`]); returns whether the symbol was found.
pub fn ops_threads_here(n: i32) -> bool {
    #[cfg(unix)]
    {
        // libtorch sets a thread's OpenMP count lazily, at the thread's first parallel op,
        // from the process-wide `tch::set_num_threads`; have that happen first, then override.
        let _ = tch::get_num_threads();
        // SAFETY: `omp_set_num_threads` has this C signature in every OpenMP runtime.
        let set: Option<extern "C" fn(libc::c_int)> =
            unsafe { loaded_function(c"omp_set_num_threads") };
        set.map(|set| set(n)).is_some()
    }
    #[cfg(not(unix))]
    false
}

/// The function `name` of the libraries this process has loaded (libtorch, its OpenMP), as the
/// function-pointer type `F`; None where no loaded library has it.
///
/// # Safety
/// `F` must be a function-pointer type with the symbol's real signature.
#[cfg(unix)]
pub(crate) unsafe fn loaded_function<F: Copy>(name: &std::ffi::CStr) -> Option<F> {
    const { assert!(size_of::<F>() == size_of::<*mut libc::c_void>()) };
    // SAFETY: dlsym with RTLD_DEFAULT and a NUL-terminated name has no preconditions.
    let sym = unsafe { libc::dlsym(libc::RTLD_DEFAULT, name.as_ptr()) };
    // SAFETY: a non-null symbol of a function, as a pointer of the same size (the caller vouches
    // for the signature).
    (!sym.is_null()).then(|| unsafe { std::mem::transmute_copy::<*mut libc::c_void, F>(&sym) })
}

/// Largest allocation glibc serves from its heaps rather than a fresh mapping (its maximum).
const MMAP_THRESHOLD: i32 = 32 << 20;
/// Free memory glibc keeps at the top of a heap before handing it back to the kernel.
const TRIM_THRESHOLD: i32 = 256 << 20;

/// Makes glibc's allocator keep freed memory for the next step instead of handing it back to
/// the kernel. libtorch's activations and libjpeg-turbo's buffers are allocated and freed
/// again at every step, and with glibc's defaults many of them land on fresh pages that the
/// kernel faults in and zeroes each time: 10 % of `evr bench env`'s CPU went to the kernel.
/// Process-wide; the `evr` binary calls it once at start. False only if glibc refused a
/// setting (other C libraries have nothing to set).
pub fn keep_freed_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallopt only sets allocator parameters; it is safe to call at any time.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
                && libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Kind, Tensor};

    #[test]
    fn conv_forward_runs_on_the_best_device() {
        let d = best_device();
        let x = Tensor::ones([1, 3, 8, 8], (Kind::Float, d));
        let w = Tensor::ones([2, 3, 3, 3], (Kind::Float, d));
        let y = x.conv2d(&w, None::<Tensor>, [1, 1], [1, 1], [1, 1], 1);
        assert_eq!(y.size(), vec![1, 2, 8, 8]);
        // Interior pixels sum 3×3×3 ones.
        assert_eq!(y.double_value(&[0, 0, 4, 4]), 27.0);
        assert!(describe().contains("libtorch"));
    }

    #[test]
    fn glibc_takes_the_allocator_settings() {
        assert!(keep_freed_memory());
    }

    #[test]
    fn single_threaded_ops_apply_to_the_calling_thread_only() {
        // A process-wide count, as `evr train --threads` sets it, is applied lazily per thread.
        let before = tch::get_num_threads();
        tch::set_num_threads(before);
        let inside = std::thread::spawn(|| {
            let found = single_threaded_ops_here();
            let _ = Tensor::ones([64, 64], (Kind::Float, Device::Cpu)).sum(Kind::Float);
            (found, tch::get_num_threads())
        })
        .join()
        .unwrap();
        assert_eq!(inside, (true, 1), "libtorch's OpenMP is loaded and obeys");
        assert_eq!(tch::get_num_threads(), before);
    }
}

/// A device as `--device` and `run.json` name it: `cpu`, `cuda` or `cuda:N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum DeviceSpec {
    /// The CPU.
    #[default]
    Cpu,
    /// A CUDA device (`None`: `cuda`, the first).
    Cuda(Option<usize>),
}

impl std::str::FromStr for DeviceSpec {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<DeviceSpec, String> {
        match s {
            "cpu" => Ok(DeviceSpec::Cpu),
            "cuda" => Ok(DeviceSpec::Cuda(None)),
            _ => s
                .strip_prefix("cuda:")
                .and_then(|n| n.parse().ok())
                .map(|n| DeviceSpec::Cuda(Some(n)))
                .ok_or_else(|| format!("`{s}`: want cpu, cuda or cuda:N")),
        }
    }
}

impl std::fmt::Display for DeviceSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DeviceSpec::Cpu => f.write_str("cpu"),
            DeviceSpec::Cuda(None) => f.write_str("cuda"),
            DeviceSpec::Cuda(Some(n)) => write!(f, "cuda:{n}"),
        }
    }
}

impl TryFrom<String> for DeviceSpec {
    type Error = String;

    fn try_from(s: String) -> std::result::Result<DeviceSpec, String> {
        s.parse()
    }
}

impl From<DeviceSpec> for String {
    fn from(d: DeviceSpec) -> String {
        d.to_string()
    }
}

impl DeviceSpec {
    /// The libtorch device; a CUDA device must exist in this libtorch.
    pub fn device(self) -> crate::Result<Device> {
        let n = match self {
            DeviceSpec::Cpu => return Ok(Device::Cpu),
            DeviceSpec::Cuda(n) => n.unwrap_or(0),
        };
        if tch::Cuda::is_available() && n < tch::Cuda::device_count() as usize {
            Ok(Device::Cuda(n))
        } else {
            Err(crate::Error::Device {
                name: self.to_string(),
                message: format!(
                    "this libtorch sees no such CUDA device (it is {})",
                    describe()
                ),
            })
        }
    }
}

#[cfg(test)]
mod spec_tests {
    use super::*;

    #[test]
    fn device_names_round_trip_and_bad_ones_are_named() {
        for s in ["cpu", "cuda", "cuda:1"] {
            let d: DeviceSpec = s.parse().unwrap();
            assert_eq!(d.to_string(), s);
            let json = serde_json::to_string(&d).unwrap();
            assert_eq!(json, format!("\"{s}\""));
            assert_eq!(serde_json::from_str::<DeviceSpec>(&json).unwrap(), d);
        }
        let e = "gpu".parse::<DeviceSpec>().unwrap_err();
        assert!(e.contains("`gpu`") && e.contains("cuda:N"), "{e}");
        assert!(serde_json::from_str::<DeviceSpec>("\"cuda:x\"").is_err());
        assert_eq!(DeviceSpec::Cpu.device().unwrap(), Device::Cpu);
    }
}
