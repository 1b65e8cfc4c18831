//! Buffers of `f32` that start on a cache line, for the fused kernel's 16-lane loads and stores.

/// Values of `f32` in one 64-byte cache line.
const LINE: usize = 16;

/// One cache line of `f32`: the element of [`Aligned`].
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C, align(64))]
struct Line([f32; LINE]);

/// A buffer of `f32` that starts on a 64-byte boundary, so that a 16-lane load or store of a row that
/// starts at a multiple of 16 values touches one cache line, not two (the allocator aligns a `Vec<f32>`
/// to 16 bytes only; the fused update took 1.11-1.14x the time with its activations 16 bytes off a
/// line, on a Skylake-SP Xeon).
#[derive(Debug, Clone)]
pub(crate) struct Aligned {
    lines: Vec<Line>,
    len: usize,
}

impl Aligned {
    /// `len` zeros.
    pub fn zeros(len: usize) -> Self {
        Self {
            lines: vec![Line([0.0; LINE]); len.div_ceil(LINE)],
            len,
        }
    }
}

impl std::ops::Deref for Aligned {
    type Target = [f32];

    fn deref(&self) -> &[f32] {
        &bytemuck::cast_slice(&self.lines)[..self.len]
    }
}

impl std::ops::DerefMut for Aligned {
    fn deref_mut(&mut self) -> &mut [f32] {
        &mut bytemuck::cast_slice_mut(&mut self.lines)[..self.len]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_buffer_and_its_clone_start_on_a_cache_line_and_hold_exactly_their_values() {
        for len in [0, 1, 15, 16, 17, 14 * 64, 128 * 64 + 3] {
            let mut a = Aligned::zeros(len);
            assert_eq!(a.len(), len);
            assert!(a.iter().all(|&v| v == 0.0));
            for (i, v) in a.iter_mut().enumerate() {
                *v = i as f32;
            }
            let b = a.clone();
            for buffer in [&a, &b] {
                assert_eq!(buffer.as_ptr() as usize % 64, 0, "len {len}");
                assert!(buffer.iter().enumerate().all(|(i, &v)| v == i as f32));
            }
        }
    }
}
