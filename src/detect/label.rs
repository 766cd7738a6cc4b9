//! Connected regions among a frame's few pixels of interest (the ones the
//! table's model leaves, or the bright ones among them), with buffers kept
//! between frames: a frame-sized label per pixel, zero but where a frame
//! labelled, and cleared by those pixels.

/// Which neighbours join a pixel's region.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Connectivity {
    /// Left, right, above, below.
    Four,
    /// And the diagonals.
    Eight,
}

#[derive(Default)]
pub(super) struct Labels {
    label: Vec<u32>,
    /// Union-find over the first pass's labels; `remap` their final numbers.
    parent: Vec<u32>,
    remap: Vec<u32>,
}

impl Labels {
    /// Labels the regions of equal, non-zero `values` (a frame of `width`
    /// columns, row by row) among `pixels` (their indices, in raster order;
    /// every non-zero value's pixel is among them). Regions are numbered
    /// from 1 in the order of their first pixel; the count is returned.
    pub(super) fn label(
        &mut self,
        values: &[u8],
        width: usize,
        pixels: &[u32],
        connectivity: Connectivity,
    ) -> usize {
        if self.label.len() < values.len() {
            self.label = vec![0; values.len()];
        }
        // Slices, not the buffers: a store through a `Vec` makes the next
        // read of it reload its length.
        let Labels {
            label,
            parent,
            remap,
        } = self;
        let label = &mut label[..];
        parent.clear();
        parent.push(0);
        let eight = connectivity == Connectivity::Eight;
        for (k, x, _) in in_rows(pixels, width) {
            let v = values[k];
            if v == 0 {
                continue;
            }
            // Eight-connected, a pixel joined to the one above is joined to
            // every neighbour of its value already (each is that one's
            // neighbour, or its left one's, labelled before): its label will do.
            if eight && k >= width && values[k - width] == v && label[k - width] != 0 {
                label[k] = label[k - width];
                continue;
            }
            let mut neighbours = [usize::MAX; 4];
            if x > 0 {
                neighbours[0] = k - 1;
            }
            if k >= width {
                neighbours[1] = k - width;
                if eight {
                    if x > 0 {
                        neighbours[2] = k - width - 1;
                    }
                    if x + 1 < width {
                        neighbours[3] = k - width + 1;
                    }
                }
            }
            let mut mine = 0;
            for n in neighbours {
                if n == usize::MAX || values[n] != v || label[n] == 0 {
                    continue;
                }
                let root = find(parent, label[n]);
                mine = match mine {
                    0 => root,
                    m => union(parent, m, root),
                };
            }
            if mine == 0 {
                mine = parent.len() as u32;
                parent.push(mine);
            }
            label[k] = mine;
        }
        remap.clear();
        remap.resize(parent.len(), 0);
        let remap = &mut remap[..];
        let mut count = 0;
        for &k in pixels {
            let k = k as usize;
            if label[k] == 0 {
                continue;
            }
            let root = find(parent, label[k]) as usize;
            if remap[root] == 0 {
                count += 1;
                remap[root] = count;
            }
            label[k] = remap[root];
        }
        count as usize
    }

    /// Every pixel's region (0 for none), as long as the last frame labelled at least.
    pub(super) fn all(&self) -> &[u32] {
        &self.label
    }

    /// The region of pixel `k`, 0 for none.
    pub(super) fn at(&self, k: usize) -> u32 {
        self.label.get(k).copied().unwrap_or(0)
    }

    /// Back to no region at `pixels`.
    pub(super) fn clear(&mut self, pixels: &[u32]) {
        for &k in pixels {
            if let Some(l) = self.label.get_mut(k as usize) {
                *l = 0;
            }
        }
    }
}

/// Each of `pixels` (indices in raster order, in a frame `width` wide) with
/// its column and row, found by following the rows, not by dividing.
pub(super) fn in_rows(
    pixels: &[u32],
    width: usize,
) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
    let (mut row, mut y) = (0, 0);
    pixels.iter().map(move |&k| {
        let k = k as usize;
        while k >= row + width {
            (row, y) = (row + width, y + 1);
        }
        (k, k - row, y)
    })
}

/// The root of label `l`, halving the path to it on the way.
fn find(parent: &mut [u32], mut l: u32) -> u32 {
    while parent[l as usize] != l {
        let grand = parent[parent[l as usize] as usize];
        parent[l as usize] = grand;
        l = grand;
    }
    l
}

/// Joins two roots under the lower; that one.
fn union(parent: &mut [u32], a: u32, b: u32) -> u32 {
    let (low, high) = (a.min(b), a.max(b));
    parent[high as usize] = low;
    low
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regions_are_the_connected_ones_of_a_flood_fill() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let (width, height) = (23, 17);
        for _ in 0..200 {
            let values: Vec<u8> = (0..width * height).map(|_| rng.gen_range(0..3)).collect();
            let pixels: Vec<u32> = (0..values.len() as u32).collect();
            for connectivity in [Connectivity::Four, Connectivity::Eight] {
                let mut labels = Labels::default();
                let count = labels.label(&values, width, &pixels, connectivity);
                // By flood fill, numbered by first pixel.
                let mut truth = vec![0u32; values.len()];
                let mut regions = 0;
                for start in 0..values.len() {
                    if values[start] == 0 || truth[start] != 0 {
                        continue;
                    }
                    regions += 1;
                    truth[start] = regions;
                    let mut todo = vec![start];
                    while let Some(k) = todo.pop() {
                        let (x, y) = ((k % width) as i32, (k / width) as i32);
                        for (dx, dy) in [
                            (-1, -1),
                            (0, -1),
                            (1, -1),
                            (-1, 0),
                            (1, 0),
                            (-1, 1),
                            (0, 1),
                            (1, 1),
                        ] {
                            let diagonal = dx != 0 && dy != 0;
                            let (nx, ny) = (x + dx, y + dy);
                            if (diagonal && connectivity == Connectivity::Four)
                                || nx < 0
                                || ny < 0
                                || nx >= width as i32
                                || ny >= height as i32
                            {
                                continue;
                            }
                            let n = ny as usize * width + nx as usize;
                            if values[n] == values[k] && truth[n] == 0 {
                                truth[n] = regions;
                                todo.push(n);
                            }
                        }
                    }
                }
                assert_eq!(count, regions as usize);
                let got: Vec<u32> = (0..values.len()).map(|k| labels.at(k)).collect();
                assert_eq!(got, truth, "{connectivity:?}");
            }
        }
    }

    #[test]
    fn regions_are_numbered_by_their_first_pixel_and_joined_as_connected() {
        // A U of 1s (joined at the bottom), a diagonal pair of 2s, a lone 1.
        #[rustfmt::skip]
        let values: Vec<u8> = vec![
            1, 0, 1, 0, 2,
            1, 0, 1, 2, 0,
            1, 1, 1, 0, 1,
        ];
        let pixels: Vec<u32> = (0..values.len() as u32).collect();
        let mut labels = Labels::default();
        assert_eq!(labels.label(&values, 5, &pixels, Connectivity::Eight), 3);
        let got: Vec<u32> = (0..values.len()).map(|k| labels.at(k)).collect();
        assert_eq!(got, vec![1, 0, 1, 0, 2, 1, 0, 1, 2, 0, 1, 1, 1, 0, 3]);
        labels.clear(&pixels);
        // Four-connected, the 2s come apart.
        assert_eq!(labels.label(&values, 5, &pixels, Connectivity::Four), 4);
        assert_eq!((labels.at(4), labels.at(8)), (2, 3));
        labels.clear(&pixels);
        assert!((0..values.len()).all(|k| labels.at(k) == 0));
    }
}
