//! The network-on-chip and the chip-to-chip links (spec §4): where each core
//! sits, how many hops a spike travels, and the barrier-time exchange that
//! moves every spike message to its destination core's input queue.
//!
//! A chip is an 8 × 4 grid of tiles with 4 cores each (core `c` is in tile
//! `c / 4`, tile `t` at x = `t % 8`, y = `t / 8`). Boards lay chips out in
//! rows of [`BOARD_CHIPS_X`]. Routing is dimension-ordered: east–west first,
//! then north–south; a spike to another chip crosses the chip grid the same
//! way and counts chip-to-chip hops separately.

use crate::core::{CoreState, SpikeMsg};
use crate::spec::{BOARD_CHIPS_X, CORES_PER_TILE, TILES_X};
use crate::types::CoreAddr;

/// The hops one spike message travels.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Hops {
    /// Tile-to-tile hops east–west.
    pub east_west: u32,
    /// Tile-to-tile hops north–south.
    pub north_south: u32,
    /// Chip-to-chip hops east–west.
    pub chip_east_west: u32,
    /// Chip-to-chip hops north–south.
    pub chip_north_south: u32,
}

impl Hops {
    /// One byte per field: a chip is 8 × 4 tiles, and chip hops above 255
    /// (a board wider than any built) saturate.
    pub fn pack(self) -> u32 {
        let b = |x: u32| x.min(255);
        b(self.east_west) | b(self.north_south) << 8 | b(self.chip_east_west) << 16 | b(self.chip_north_south) << 24
    }

    /// Adds a packed [`Hops::pack`] word.
    #[inline(always)]
    pub fn add_packed(&mut self, w: u32) {
        self.east_west += w & 0xff;
        self.north_south += (w >> 8) & 0xff;
        self.chip_east_west += (w >> 16) & 0xff;
        self.chip_north_south += w >> 24;
    }
}

/// Tile coordinates (x, y) of a core within its chip.
pub fn tile_xy(core: u8) -> (u32, u32) {
    let tile = core as usize / CORES_PER_TILE;
    ((tile % TILES_X) as u32, (tile / TILES_X) as u32)
}

/// Chip coordinates (x, y) of a chip on its board.
pub fn chip_xy(chip: u16) -> (u32, u32) {
    ((chip as usize % BOARD_CHIPS_X) as u32, (chip as usize / BOARD_CHIPS_X) as u32)
}

/// Hops from `src` to `dst`. Two cores of one tile are 0 hops apart.
pub fn hops(src: CoreAddr, dst: CoreAddr) -> Hops {
    let (sx, sy) = tile_xy(src.core);
    let (dx, dy) = tile_xy(dst.core);
    let (scx, scy) = chip_xy(src.chip);
    let (dcx, dcy) = chip_xy(dst.chip);
    Hops {
        east_west: sx.abs_diff(dx),
        north_south: sy.abs_diff(dy),
        chip_east_west: scx.abs_diff(dcx),
        chip_north_south: scy.abs_diff(dcy),
    }
}

/// The barrier-time spike exchange: every message in every core's outbox, in
/// core order and then in send order, lands in its destination core's input
/// queue for the next step. This is the one place spikes cross cores and
/// chips; a multi-process board replaces it with a rank-to-rank exchange.
pub fn exchange(states: &mut [CoreState]) {
    for src in 0..states.len() {
        let n = states[src].outbox().len();
        for k in 0..n {
            let SpikeMsg { core, axon } = states[src].outbox()[k];
            states[core as usize].push_inbox(axon);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiles_and_hops() {
        assert_eq!(tile_xy(0), (0, 0));
        assert_eq!(tile_xy(3), (0, 0));
        assert_eq!(tile_xy(4), (1, 0));
        assert_eq!(tile_xy(127), (7, 3));
        assert_eq!(hops(CoreAddr::new(0, 0), CoreAddr::new(0, 3)), Hops::default());
        let h = hops(CoreAddr::new(0, 0), CoreAddr::new(0, 127));
        assert_eq!((h.east_west, h.north_south), (7, 3));
        let h = hops(CoreAddr::new(0, 4), CoreAddr::new(9, 4));
        assert_eq!((h.east_west, h.north_south, h.chip_east_west, h.chip_north_south), (0, 0, 1, 1));
    }
}
