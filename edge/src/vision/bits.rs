//! Packing 0/1 flag bytes into bit sets: vectorised loops write one byte
//! per item (0 or 1), bit sets let the consumer visit the set items by
//! `trailing_zeros` or combine rows word by word.

/// Packs up to 64 flag bytes (each 0 or 1) into a word: bit `i` is
/// `flags[i]`. A multiply gathers the low bits of eight bytes at a time.
#[inline]
pub fn pack_flags(flags: &[u8]) -> u64 {
    debug_assert!(flags.len() <= 64);
    let mut word = 0u64;
    for (byte, chunk) in flags.chunks(8).enumerate() {
        let mut eight = [0u8; 8];
        eight[..chunk.len()].copy_from_slice(chunk);
        word |= (u64::from_le_bytes(eight).wrapping_mul(0x0102_0408_1020_4080) >> 56) << (8 * byte);
    }
    word
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_flag_lands_on_its_bit() {
        for len in [0usize, 1, 7, 8, 9, 63, 64] {
            for set in 0..len {
                let mut flags = vec![0u8; len];
                flags[set] = 1;
                assert_eq!(pack_flags(&flags), 1 << set, "len {len} flag {set}");
            }
            let all = vec![1u8; len];
            let expected = if len == 64 {
                u64::MAX
            } else {
                (1u64 << len) - 1
            };
            assert_eq!(pack_flags(&all), expected, "len {len}");
        }
    }
}
