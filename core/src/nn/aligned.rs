//! Buffers that start on a 64-byte boundary, for the matrices the products write: a layer's
//! outputs and gradients and the weight gradients. Their rows (a sample's 256 outputs, a weight
//! matrix's column) then start on cache lines too, and the AMX kernel's tile stores, which are
//! about twice as slow on rows that straddle two lines, run at full speed: measured with
//! `auvtrack bench gemm`'s shapes, 420 -> 909 GFLOP/s for the weight gradients (K = 64), +20 to
//! +40 % for the others. A `Vec<f32>` from the allocator starts 16 bytes past a line.

use std::ops::{Deref, DerefMut};

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// One cache line's worth (or more) of elements, aligned to the line.
#[repr(C, align(64))]
#[derive(Clone, Copy)]
struct Line<T>([T; 16]);

/// A fixed-length buffer of `T` whose first element is 64-byte aligned; it derefs to a slice
/// and (de)serialises as a `Vec<T>` does.
#[derive(Clone)]
pub struct AlignedVec<T> {
    lines: Vec<Line<T>>,
    len: usize,
}

impl<T: Copy + Default> AlignedVec<T> {
    /// Lines hold their elements back to back only if 16 of them fill whole lines.
    const CONTIGUOUS: () = assert!(std::mem::size_of::<[T; 16]>().is_multiple_of(64));

    /// `len` copies of `T::default()` (zero for the networks' scalars).
    pub fn zeros(len: usize) -> Self {
        let () = Self::CONTIGUOUS;
        Self {
            lines: vec![Line([T::default(); 16]); len.div_ceil(16)],
            len,
        }
    }

    /// A copy of `values`.
    pub fn from_slice(values: &[T]) -> Self {
        let mut out = Self::zeros(values.len());
        out.copy_from_slice(values);
        out
    }
}

impl<T> Deref for AlignedVec<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        // SAFETY: `lines` holds at least `len` elements back to back (`CONTIGUOUS`, checked
        // in `zeros`, the only constructor), all initialised.
        unsafe { std::slice::from_raw_parts(self.lines.as_ptr().cast(), self.len) }
    }
}

impl<T> DerefMut for AlignedVec<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        // SAFETY: as in `deref`, and `self` is borrowed mutably.
        unsafe { std::slice::from_raw_parts_mut(self.lines.as_mut_ptr().cast(), self.len) }
    }
}

impl<T: std::fmt::Debug> std::fmt::Debug for AlignedVec<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

impl<T: Serialize> Serialize for AlignedVec<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self[..].serialize(s)
    }
}

impl<'de, T: Deserialize<'de> + Copy + Default> Deserialize<'de> for AlignedVec<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Vec::<T>::deserialize(d).map(|v| Self::from_slice(&v))
    }
}

#[cfg(test)]
mod tests {
    use super::AlignedVec;

    #[test]
    fn starts_on_a_cache_line_holds_its_values_and_serialises_as_a_vec() {
        for len in [0, 1, 15, 16, 17, 1000] {
            let values: Vec<f32> = (0..len).map(|i| i as f32 * 0.5).collect();
            let a = AlignedVec::from_slice(&values);
            assert_eq!(a.as_ptr() as usize % 64, 0);
            assert_eq!(&a[..], &values[..]);
            let text = serde_json::to_string(&a).unwrap();
            assert_eq!(text, serde_json::to_string(&values).unwrap());
            let back: AlignedVec<f32> = serde_json::from_str(&text).unwrap();
            assert_eq!(&back[..], &values[..]);
            assert_eq!(AlignedVec::<f64>::zeros(len).as_ptr() as usize % 64, 0);
        }
    }
}
