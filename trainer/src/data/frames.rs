//! The frame memory of batches: one byte buffer per batch, handed back to the loader's pool
//! when the batch is dropped and reused for a later one, so decoding writes into pages that
//! are already mapped. At paper size a batch is 135 MB; decoding into a fresh mapping each time
//! ran at about 0.73× the speed of decoding into a reused one (page faults and the kernel's
//! zeroing, `docs/benchmarks.md`).
use crate::{Error, Result};
use std::sync::{Arc, Mutex};
use tch::{Device, Kind, Tensor};

/// Buffers given back by dropped batches, waiting for the next ones.
#[derive(Debug)]
pub(crate) struct FramePool {
    free: Mutex<Vec<Vec<u8>>>,
    keep: usize,
}

impl FramePool {
    /// A pool that keeps at most `keep` idle buffers (more are freed).
    pub(crate) fn new(keep: usize) -> Arc<FramePool> {
        Arc::new(FramePool {
            free: Mutex::new(Vec::new()),
            keep,
        })
    }

    /// A buffer for frames of `shape` [B,S,H,W,3]: an idle one of that size if there is one,
    /// else a new one. Its contents are unspecified: the loader overwrites every byte.
    pub(crate) fn take(self: &Arc<Self>, shape: [i64; 5]) -> Result<FrameBuffer> {
        let len = shape
            .iter()
            .try_fold(1usize, |n, &d| {
                usize::try_from(d).ok().and_then(|d| n.checked_mul(d))
            })
            .ok_or_else(|| Error::Shape(format!("frame buffer of shape {shape:?}")))?;
        let reused = {
            let mut free = self.free.lock().unwrap_or_else(|p| p.into_inner());
            let at = free.iter().position(|b| b.len() == len);
            at.map(|i| free.swap_remove(i))
        };
        let data = reused.unwrap_or_else(|| {
            // Zeroed by the allocator (fresh pages), advised before the first write.
            let mut v = vec![0u8; len];
            advise_huge_pages(&mut v);
            v
        });
        Ok(FrameBuffer {
            data,
            shape,
            pool: Some(Arc::clone(self)),
        })
    }
}

/// Frames [B,S,H,W,3] u8 of one batch; the buffer goes back to its pool on drop.
pub struct FrameBuffer {
    data: Vec<u8>,
    shape: [i64; 5],
    pool: Option<Arc<FramePool>>,
}

impl FrameBuffer {
    /// [B,S,H,W,3].
    pub fn shape(&self) -> [i64; 5] {
        self.shape
    }

    /// The bytes, row-major in [`FrameBuffer::shape`].
    pub fn bytes(&self) -> &[u8] {
        &self.data
    }

    /// The bytes, to fill.
    pub(crate) fn bytes_mut(&mut self) -> &mut [u8] {
        &mut self.data
    }

    /// An owned u8 tensor of the frames (a copy).
    pub fn to_tensor(&self) -> Tensor {
        Tensor::from_slice(&self.data).view(self.shape)
    }

    /// `f` of a tensor that borrows the buffer (no copy). The view lives only during the call;
    /// `f` must not keep it or a view of it. A result that still shares the buffer's memory is
    /// copied, so the returned tensor never outlives what it points at.
    pub(crate) fn map_view(&self, f: impl FnOnce(&Tensor) -> Result<Tensor>) -> Result<Tensor> {
        let strides = [
            self.shape[1] * self.shape[2] * self.shape[3] * self.shape[4],
            self.shape[2] * self.shape[3] * self.shape[4],
            self.shape[3] * self.shape[4],
            self.shape[4],
            1,
        ];
        // SAFETY: the view points at `self.data`, which is borrowed (immutably) for the whole
        // call and is exactly as long as `shape` says; the view is dropped before returning,
        // and a result overlapping the buffer is copied below.
        let view = unsafe {
            Tensor::from_blob(
                self.data.as_ptr(),
                &self.shape,
                &strides,
                Kind::Uint8,
                Device::Cpu,
            )
        };
        let out = f(&view)?;
        drop(view);
        let (lo, hi) = (
            self.data.as_ptr() as usize,
            self.data.as_ptr() as usize + self.data.len(),
        );
        let shares = out.device() == Device::Cpu && out.numel() > 0 && {
            let p = out.data_ptr() as usize;
            p >= lo && p < hi
        };
        Ok(if shares { out.copy() } else { out })
    }
}

impl std::fmt::Debug for FrameBuffer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrameBuffer")
            .field("shape", &self.shape)
            .finish_non_exhaustive()
    }
}

impl Drop for FrameBuffer {
    fn drop(&mut self) {
        if let Some(pool) = self.pool.take() {
            let mut free = pool.free.lock().unwrap_or_else(|p| p.into_inner());
            if free.len() < pool.keep {
                free.push(std::mem::take(&mut self.data));
            }
        }
    }
}

/// Asks Linux to back `bytes` with transparent huge pages before they are first written: 512×
/// fewer page faults on a big buffer. Advice only: where THP is off, or on other systems,
/// nothing changes.
fn advise_huge_pages(bytes: &mut [u8]) {
    #[cfg(target_os = "linux")]
    {
        // Below a few huge pages the buffer may share a heap arena with other allocations.
        const MIN: usize = 8 << 20;
        if bytes.len() < MIN {
            return;
        }
        // SAFETY: sysconf has no preconditions.
        let page = usize::try_from(unsafe { libc::sysconf(libc::_SC_PAGESIZE) }).unwrap_or(4096);
        let start = (bytes.as_mut_ptr() as usize).next_multiple_of(page);
        let end = (bytes.as_mut_ptr() as usize + bytes.len()) / page * page;
        if end > start {
            // SAFETY: [start, end) lies inside `bytes`, which this thread holds mutably;
            // MADV_HUGEPAGE changes neither the mapping's contents nor its validity.
            unsafe {
                libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = bytes;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dropped_buffer_is_reused_and_views_are_not_kept() {
        let pool = FramePool::new(1);
        let shape = [1, 2, 3, 4, 3];
        let mut a = pool.take(shape).unwrap();
        a.bytes_mut()
            .iter_mut()
            .enumerate()
            .for_each(|(i, b)| *b = i as u8);
        let ptr = a.bytes().as_ptr();
        // A result that is the view itself is copied out of the buffer.
        let same = a.map_view(|t| Ok(t.shallow_clone())).unwrap();
        assert_ne!(same.data_ptr() as usize, ptr as usize);
        assert!(same.equal(&a.to_tensor()));
        let float = a.map_view(|t| Ok(t.to_kind(Kind::Float))).unwrap();
        assert_eq!(float.double_value(&[0, 1, 2, 3, 2]), 71.0);
        drop(a);
        let b = pool.take(shape).unwrap();
        assert_eq!(
            b.bytes().as_ptr(),
            ptr,
            "the idle buffer is handed out again"
        );
        // Another size gets a new buffer; a second idle one beyond `keep` is freed.
        let c = pool.take([1, 1, 1, 1, 3]).unwrap();
        assert_eq!(c.bytes().len(), 3);
        drop(b);
        drop(c);
        assert_eq!(pool.free.lock().unwrap().len(), 1);
        assert!(same.equal(&float.to_kind(Kind::Uint8)));
    }
}
