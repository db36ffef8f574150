//! Numeric precision of the perception's forward passes: fp32, or bf16 autocast — libtorch's
//! automatic mixed precision, which runs convolutions and matrix products in bf16 and keeps the
//! weights, the optimiser, reductions and losses in fp32. bf16 has fp32's exponent range, so no
//! loss scaling is needed (fp16 would need it).
//!
//! tch 0.26 wraps only the CUDA autocast switch, in fp16. libtorch's device-typed switches and
//! its dtype setter (`at::autocast::set_autocast_enabled`/`set_autocast_dtype`) are C++
//! functions torch-sys does not wrap, so they are looked up in the loaded libtorch by their
//! Itanium names ([`crate::device::loaded_function`], which also finds OpenMP's). Autocast
//! state is per thread in libtorch, so a guard on one thread leaves the others in fp32.

use crate::device::loaded_function;
use crate::{Error, Result};
use std::sync::OnceLock;
use tch::Device;

/// The precision of forward passes (`--precision`).
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// Everything in fp32 (the default; bit-exact resume on the CPU).
    #[default]
    Fp32,
    /// bf16 autocast: convolutions and matrix products in bf16, the rest in fp32. Meant for
    /// CUDA GPUs with bf16 tensor cores (A100, H100); it runs on the CPU too, slowly where the
    /// CPU has no bf16 instructions.
    Bf16,
}

impl std::fmt::Display for Precision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Precision::Fp32 => "fp32",
            Precision::Bf16 => "bf16",
        })
    }
}

/// c10's `DeviceType` codes (`enum class DeviceType : int8_t`).
const DEVICE_CPU: i8 = 0;
const DEVICE_CUDA: i8 = 1;
/// c10's `ScalarType::BFloat16`.
const SCALAR_BF16: i8 = 15;

/// libtorch's `at::autocast` entry points.
struct Api {
    is_enabled: extern "C" fn(i8) -> bool,
    set_enabled: extern "C" fn(i8, bool),
    get_dtype: extern "C" fn(i8) -> i8,
    set_dtype: extern "C" fn(i8, i8),
    increment_nesting: extern "C" fn() -> libc::c_int,
    decrement_nesting: extern "C" fn() -> libc::c_int,
    clear_cache: extern "C" fn(),
}

fn api() -> Option<&'static Api> {
    static API: OnceLock<Option<Api>> = OnceLock::new();
    API.get_or_init(|| {
        // Make sure libtorch is loaded and initialised before looking into it.
        let _ = tch::get_num_threads();
        // SAFETY: these are the C++ signatures of libtorch's `at::autocast` functions
        // (ATen/autocast_mode.h); `DeviceType` and `ScalarType` are `int8_t` enums, passed as
        // such by the Itanium C++ ABI, and C++ `bool` is Rust's `bool`.
        unsafe {
            Some(Api {
                is_enabled: loaded_function(
                    c"_ZN2at8autocast19is_autocast_enabledEN3c1010DeviceTypeE",
                )?,
                set_enabled: loaded_function(
                    c"_ZN2at8autocast20set_autocast_enabledEN3c1010DeviceTypeEb",
                )?,
                get_dtype: loaded_function(
                    c"_ZN2at8autocast18get_autocast_dtypeEN3c1010DeviceTypeE",
                )?,
                set_dtype: loaded_function(
                    c"_ZN2at8autocast18set_autocast_dtypeEN3c1010DeviceTypeENS1_10ScalarTypeE",
                )?,
                increment_nesting: loaded_function(c"_ZN2at8autocast17increment_nestingEv")?,
                decrement_nesting: loaded_function(c"_ZN2at8autocast17decrement_nestingEv")?,
                clear_cache: loaded_function(c"_ZN2at8autocast11clear_cacheEv")?,
            })
        }
    })
    .as_ref()
}

/// Restores the thread's autocast state when dropped (also on unwinding).
struct Guard {
    api: &'static Api,
    device: i8,
    was_enabled: bool,
    old_dtype: i8,
}

impl Drop for Guard {
    fn drop(&mut self) {
        if (self.api.decrement_nesting)() == 0 {
            (self.api.clear_cache)();
        }
        (self.api.set_enabled)(self.device, self.was_enabled);
        (self.api.set_dtype)(self.device, self.old_dtype);
    }
}

/// Whether bf16 autocast is on for `device` on this thread.
pub fn autocast_enabled(device: Device) -> bool {
    match (api(), device_code(device)) {
        (Some(api), Ok(d)) => (api.is_enabled)(d),
        _ => false,
    }
}

fn device_code(device: Device) -> Result<i8> {
    match device {
        Device::Cpu => Ok(DEVICE_CPU),
        Device::Cuda(_) => Ok(DEVICE_CUDA),
        other => Err(Error::Options {
            option: "--precision bf16".into(),
            message: format!("autocast is wired for cpu and cuda only, not {other:?}"),
        }),
    }
}

impl Precision {
    /// Runs `f` in this precision on `device`: as it is for fp32, under bf16 autocast for
    /// bf16. Tensors `f` returns may be bf16; callers convert what they keep.
    pub fn run<T>(self, device: Device, f: impl FnOnce() -> T) -> Result<T> {
        if self == Precision::Fp32 {
            return Ok(f());
        }
        let code = device_code(device)?;
        let api = api().ok_or_else(|| Error::Options {
            option: "--precision bf16".into(),
            message:
                "this libtorch has no at::autocast::set_autocast_dtype (libtorch ≥ 2.4 needed)"
                    .into(),
        })?;
        let guard = Guard {
            api,
            device: code,
            was_enabled: (api.is_enabled)(code),
            old_dtype: (api.get_dtype)(code),
        };
        (api.set_dtype)(code, SCALAR_BF16);
        (api.set_enabled)(code, true);
        (api.increment_nesting)();
        let out = f();
        drop(guard);
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Kind, Tensor};

    #[test]
    fn bf16_runs_convolutions_in_bf16_and_restores_the_thread_state() {
        let x = Tensor::randn([2, 3, 8, 8], (Kind::Float, Device::Cpu));
        let w = Tensor::randn([4, 3, 3, 3], (Kind::Float, Device::Cpu));
        let conv = |x: &Tensor| x.conv2d(&w, None::<Tensor>, [1, 1], [1, 1], [1, 1], 1);
        let fp32 = Precision::Fp32.run(Device::Cpu, || conv(&x)).unwrap();
        assert_eq!(fp32.kind(), Kind::Float);
        assert!(!autocast_enabled(Device::Cpu));
        let (bf16, inside) = Precision::Bf16
            .run(Device::Cpu, || (conv(&x), autocast_enabled(Device::Cpu)))
            .unwrap();
        assert!(inside, "autocast is on inside the region");
        assert_eq!(bf16.kind(), Kind::BFloat16, "the convolution ran in bf16");
        assert!(!autocast_enabled(Device::Cpu), "and off again after it");
        // bf16 keeps 8 bits of mantissa: about 3 significant digits.
        let err = (bf16.to_kind(Kind::Float) - &fp32)
            .abs()
            .max()
            .double_value(&[]);
        let scale = fp32.abs().max().double_value(&[]);
        assert!(err <= 0.02 * scale, "bf16 off by {err} of {scale}");
        // Nested regions restore the outer one's state.
        let inner_then_outer = Precision::Bf16
            .run(Device::Cpu, || {
                let inner = Precision::Bf16.run(Device::Cpu, || conv(&x)).unwrap();
                (inner.kind(), autocast_enabled(Device::Cpu))
            })
            .unwrap();
        assert_eq!(inner_then_outer, (Kind::BFloat16, true));
        assert!(!autocast_enabled(Device::Cpu));
    }

    #[test]
    fn precision_names_round_trip() {
        for p in [Precision::Fp32, Precision::Bf16] {
            let json = serde_json::to_string(&p).unwrap();
            assert_eq!(json, format!("\"{p}\""));
            assert_eq!(serde_json::from_str::<Precision>(&json).unwrap(), p);
        }
    }
}
