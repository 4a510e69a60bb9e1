//! The network-on-chip and the chip-to-chip links (spec §4): where each core
//! sits and how many hops a spike travels. (The spikes themselves move in
//! `shard`.)
//!
//! A chip is an 8 × 4 grid of tiles with 4 cores each (core `c` is in tile
//! `c / 4`, tile `t` at x = `t % 8`, y = `t / 8`). Boards lay chips out in
//! rows of [`BOARD_CHIPS_X`]. Routing is dimension-ordered: east–west first,
//! then north–south; a spike to another chip crosses the chip grid the same
//! way and counts chip-to-chip hops separately.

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
    /// Adds another message's (or message set's) hops.
    #[inline]
    pub fn add(&mut self, o: Hops) {
        self.east_west += o.east_west;
        self.north_south += o.north_south;
        self.chip_east_west += o.chip_east_west;
        self.chip_north_south += o.chip_north_south;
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
