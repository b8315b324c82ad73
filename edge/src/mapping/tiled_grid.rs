//! A 2D grid over a whole building level, stored as lazily allocated square
//! tiles: a 200 m x 200 m level at 5 cm is 16 million cells, of which a walk
//! touches a small part. Cells never written read as the grid's default.
//!
//! Cell (i, j) is column i (x) and row j (y), covering
//! `[i c, (i+1) c) x [j c, (j+1) c)` in the level's frame at cell size c
//! (ARCHITECTURE.md). Tiles are [`TILE`] x [`TILE`] cells, row-major inside.

/// Tile side in cells (a power of two: cell to tile is a shift).
pub const TILE: usize = 64;
const TILE_SHIFT: usize = 6;
const TILE_MASK: usize = TILE - 1;

/// A lazily tiled grid of `T`.
#[derive(Debug, Clone)]
pub struct TiledGrid<T: Copy> {
    width: usize,
    height: usize,
    tiles_x: usize,
    default: T,
    tiles: Vec<Option<Box<[T]>>>,
    allocated: usize,
}

impl<T: Copy + PartialEq> TiledGrid<T> {
    /// A `width` x `height` grid whose cells all read `default`.
    pub fn new(width: usize, height: usize, default: T) -> TiledGrid<T> {
        let tiles_x = width.div_ceil(TILE);
        let tiles_y = height.div_ceil(TILE);
        TiledGrid {
            width,
            height,
            tiles_x,
            default,
            tiles: (0..tiles_x * tiles_y).map(|_| None).collect(),
            allocated: 0,
        }
    }

    /// Columns.
    #[inline]
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows.
    #[inline]
    pub fn height(&self) -> usize {
        self.height
    }

    /// The value of never-written cells.
    pub fn default_value(&self) -> T {
        self.default
    }

    /// Whether (i, j) is inside the grid.
    #[inline]
    pub fn contains(&self, i: i64, j: i64) -> bool {
        i >= 0 && j >= 0 && (i as usize) < self.width && (j as usize) < self.height
    }

    #[inline]
    fn tile_of(&self, i: usize, j: usize) -> (usize, usize) {
        (
            (j >> TILE_SHIFT) * self.tiles_x + (i >> TILE_SHIFT),
            ((j & TILE_MASK) << TILE_SHIFT) | (i & TILE_MASK),
        )
    }

    /// The cell's value (the default outside the grid).
    #[inline]
    pub fn get(&self, i: usize, j: usize) -> T {
        if i >= self.width || j >= self.height {
            return self.default;
        }
        let (t, k) = self.tile_of(i, j);
        match &self.tiles[t] {
            Some(tile) => tile[k],
            None => self.default,
        }
    }

    /// The cell, allocating its tile on first write. Panics outside the grid.
    #[inline]
    pub fn get_mut(&mut self, i: usize, j: usize) -> &mut T {
        assert!(
            i < self.width && j < self.height,
            "cell ({i}, {j}) outside the grid"
        );
        let (t, k) = self.tile_of(i, j);
        let default = self.default;
        let slot = &mut self.tiles[t];
        if slot.is_none() {
            *slot = Some(vec![default; TILE * TILE].into_boxed_slice());
            self.allocated += 1;
        }
        match slot {
            Some(tile) => &mut tile[k],
            None => unreachable!("the tile was just allocated"),
        }
    }

    /// Sets a cell; writing the default into an unallocated tile allocates
    /// nothing.
    #[inline]
    pub fn set(&mut self, i: usize, j: usize, value: T) {
        if value == self.default && self.tiles[self.tile_of(i, j).0].is_none() {
            return;
        }
        *self.get_mut(i, j) = value;
    }

    /// Tiles allocated so far.
    pub fn allocated_tiles(&self) -> usize {
        self.allocated
    }

    /// Bytes held by allocated tiles.
    pub fn allocated_bytes(&self) -> usize {
        self.allocated * TILE * TILE * std::mem::size_of::<T>()
    }

    /// Resets every cell to the default, keeping tiles allocated (no
    /// allocation when the grid is reused).
    pub fn fill_default(&mut self) {
        let d = self.default;
        for tile in self.tiles.iter_mut().flatten() {
            tile.fill(d);
        }
    }

    /// Whether the tile holding (i, j) is allocated.
    pub fn is_allocated(&self, i: usize, j: usize) -> bool {
        i < self.width && j < self.height && self.tiles[self.tile_of(i, j).0].is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unwritten_cells_read_the_default_and_cost_nothing() {
        // A 200 m x 200 m level at 5 cm.
        let mut g = TiledGrid::new(4000, 4000, 7u8);
        assert_eq!(g.get(3999, 3999), 7);
        assert_eq!(g.get(5000, 0), 7);
        assert_eq!(g.allocated_tiles(), 0);
        g.set(10, 10, 7);
        assert_eq!(g.allocated_tiles(), 0);
        g.set(100, 3000, 1);
        assert_eq!(g.get(100, 3000), 1);
        assert_eq!(g.get(101, 3000), 7);
        assert_eq!(g.allocated_tiles(), 1);
        assert_eq!(g.allocated_bytes(), TILE * TILE);
        *g.get_mut(3999, 0) += 1;
        assert_eq!(g.get(3999, 0), 8);
        assert_eq!(g.allocated_tiles(), 2);
        g.fill_default();
        assert_eq!(g.get(100, 3000), 7);
        assert_eq!(g.allocated_tiles(), 2);
    }

    #[test]
    fn cells_on_tile_edges_are_distinct() {
        let mut g = TiledGrid::new(130, 70, 0u32);
        for j in 0..70 {
            for i in 0..130 {
                g.set(i, j, (j * 1000 + i) as u32);
            }
        }
        for j in 0..70 {
            for i in 0..130 {
                assert_eq!(g.get(i, j), (j * 1000 + i) as u32);
            }
        }
        assert_eq!(g.allocated_tiles(), 3 * 2);
    }
}
