//! A model of the table, per frame (issue 38): the table is most of the
//! frame, so the mode of the frame's chromaticity is the table's, and its
//! spread the grain's. A pixel the model explains (of the table's
//! chromaticity, whatever its brightness: grain, shadows and vignetting
//! change how bright wood is, hardly its chromaticity) is not asked which
//! object it is. The light's colour is the mode of the chromaticity of the
//! bright pixels the table does not explain: the white cup's, the largest
//! thing of one colour on the table.

use image::RgbImage;

/// Chromaticity: (r, b) / (r + g + b), binned.
const BINS: usize = 128;

/// Pixels darker than this (r + g + b, of 765) have no chromaticity to speak
/// of: the table's, for want of a better account.
const DARK: u32 = 45;

/// The table's chromaticity and its spread, and its brightness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableModel {
    /// (r, b) / (r + g + b) at the mode.
    pub chroma: [f32; 2],
    /// Robust spread (1.4826 MAD) of each, over the pixels near the mode.
    pub spread: [f32; 2],
    /// The table's brightness (r + g + b): its median and 95th percentile.
    pub brightness: [f32; 2],
    /// `SPREADS` spreads plus `FLOOR`, and `BRIGHTER` times the 95th
    /// percentile: what `explains` asks of every pixel, worked out once.
    reach: [f32; 2],
    brightest: f32,
}

/// The middle value (the upper one of an even count) of `keys`, 0 for
/// none. They are the bits of f32s that are never negative (nor -0): as
/// such their bits are in their order, so the selection compares integers,
/// not `total_cmp`s. As Floyd and Rivest select: a sample of the keys
/// (every `SPARSE`-th) gives two values its middle lies between by a wide
/// margin; the keys between them are gathered into `between` in one pass,
/// which counts those below, and the middle is selected among the few
/// gathered. Where the middle of all is not between them (a sample far
/// from the whole), it is selected among all: the same value either way.
fn median(keys: &[u32], between: &mut Vec<u32>) -> f32 {
    let middle = keys.len() / 2;
    if middle == keys.len() {
        return 0.0;
    }
    between.clear();
    between.extend(keys.iter().step_by(SPARSE));
    let m = between.len();
    if m >= 64 {
        // The sample's middle is within about sqrt(m) / 2 of where the
        // middle of all falls in it: 4 of those either side.
        let margin = 2 * m.isqrt();
        let high = *between.select_nth_unstable(m / 2 + margin).1;
        let low = *between[..m / 2 + margin]
            .select_nth_unstable(m / 2 - margin)
            .1;
        between.resize(keys.len() + 8, 0);
        let gathered = &mut between[..];
        let (n, below) = gather(keys, [low, high], gathered);
        if (below..below + n).contains(&middle) {
            return f32::from_bits(*gathered[..n].select_nth_unstable(middle - below).1);
        }
    }
    between.clear();
    between.extend_from_slice(keys);
    f32::from_bits(*between.select_nth_unstable(middle).1)
}

/// `median`'s sample: every this-many-th key.
const SPARSE: usize = 16;

/// The keys within `low..=high` into the front of `gathered` (room for
/// eight more than `keys`), in their order: how many, and how many keys are
/// below `low`. The keys are `median`'s, below 2^31.
fn gather(keys: &[u32], [low, high]: [u32; 2], gathered: &mut [u32]) -> (usize, usize) {
    assert!(gathered.len() >= keys.len() + 8);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, and `gathered` the room.
        return unsafe { gather_avx2(keys, [low, high], gathered) };
    }
    gather_portable(keys, [low, high], gathered, (0, 0))
}

/// `gather` a key at a time, counting on from `(n, below)`.
fn gather_portable(
    keys: &[u32],
    [low, high]: [u32; 2],
    gathered: &mut [u32],
    (mut n, mut below): (usize, usize),
) -> (usize, usize) {
    for &k in keys {
        gathered[n] = k;
        n += ((low <= k) & (k <= high)) as usize;
        below += (k < low) as usize;
    }
    (n, below)
}

/// `gather` eight keys at a time: the lanes within moved to the front by a
/// permutation looked up by their mask, all eight stored, the next store
/// where the kept ones end. The keys are below 2^31, so signed comparisons
/// order them.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn gather_avx2(keys: &[u32], [low, high]: [u32; 2], gathered: &mut [u32]) -> (usize, usize) {
    use std::arch::x86_64::*;
    static COMPRESS: [[i32; 8]; 256] = {
        let mut lut = [[0; 8]; 256];
        let mut mask = 0;
        while mask < 256 {
            let (mut n, mut lane) = (0, 0);
            while lane < 8 {
                if mask >> lane & 1 == 1 {
                    lut[mask][n] = lane;
                    n += 1;
                }
                lane += 1;
            }
            mask += 1;
        }
        lut
    };
    let (lows, highs) = (
        _mm256_set1_epi32(low as i32),
        _mm256_set1_epi32(high as i32),
    );
    let mut belows = _mm256_setzero_si256();
    let mut n = 0;
    let blocks = keys.chunks_exact(8);
    let rest = blocks.remainder();
    for block in blocks {
        let k = _mm256_loadu_si256(block.as_ptr().cast());
        let below = _mm256_cmpgt_epi32(lows, k);
        let outside = _mm256_or_si256(below, _mm256_cmpgt_epi32(k, highs));
        let within = !_mm256_movemask_ps(_mm256_castsi256_ps(outside)) & 0xff;
        let order = _mm256_loadu_si256(COMPRESS[within as usize].as_ptr().cast());
        let kept = _mm256_permutevar8x32_epi32(k, order);
        _mm256_storeu_si256(gathered.as_mut_ptr().add(n).cast(), kept);
        n += within.count_ones() as usize;
        belows = _mm256_sub_epi32(belows, below);
    }
    let mut lanes = [0u32; 8];
    _mm256_storeu_si256(lanes.as_mut_ptr().cast(), belows);
    let below = lanes.iter().map(|&b| b as usize).sum();
    gather_portable(rest, [low, high], gathered, (n, below))
}

fn chroma_of(p: [u8; 3]) -> Option<([f32; 2], u32)> {
    let sum = p[0] as u32 + p[1] as u32 + p[2] as u32;
    (sum >= DARK).then(|| {
        let s = sum as f32;
        ([p[0] as f32 / s, p[2] as f32 / s], sum)
    })
}

/// Of `pixels` (at most `most`), the red, blue and brightness (r + g + b) of
/// those whose brightness `takes`, into the buffers; how many. Every pixel is
/// written, the others over by the next: no branch on the pixel. The loop
/// writes slices, not the buffers (a store through a `Vec` makes the next
/// read of it reload its length).
fn keep<'a>(
    pixels: impl Iterator<Item = &'a [u8]>,
    most: usize,
    takes: impl Fn(u32) -> bool,
    [reds, blues]: [&mut Vec<f32>; 2],
    sums: &mut Vec<u32>,
) -> usize {
    reds.resize(most + 1, 0.0);
    blues.resize(most + 1, 0.0);
    sums.resize(most + 1, 0);
    let mut n = 0;
    let (r_, b_, s_) = (&mut reds[..], &mut blues[..], &mut sums[..]);
    for p in pixels {
        let sum = p[0] as u32 + p[1] as u32 + p[2] as u32;
        (r_[n], b_[n], s_[n]) = (p[0] as f32, p[2] as f32, sum);
        n += takes(sum) as usize;
    }
    reds.truncate(n);
    blues.truncate(n);
    sums.truncate(n);
    n
}

/// How many of `bins` fall in each of `cells` bins, into `histogram`.
fn count(bins: &[u32], cells: usize, histogram: &mut Vec<u32>) {
    histogram.clear();
    histogram.resize(cells, 0);
    let h = &mut histogram[..];
    for &k in bins {
        h[k as usize] += 1;
    }
}

/// The bin of a chromaticity (0..=1). As an i32, not a usize: f32 to i32
/// converts eight at a time, f32 to u64 one by one.
fn bin(v: f32) -> usize {
    ((v * BINS as f32) as i32).min(BINS as i32 - 1) as usize
}

/// The centre of the fullest cell of a 2-D histogram, smoothed over 3x3 (the
/// first such cell in raster order). The 3x3 sums are row sums of column
/// sums: whole numbers, so the same as summed cell by cell.
fn mode(histogram: &[u32]) -> Option<([f32; 2], u32)> {
    let mut best = (0, 0usize);
    let mut row = [0u32; BINS];
    for i in 1..BINS - 1 {
        // Per cell of row i, itself and its neighbours above and below.
        let [above, middle, below] =
            [i - 1, i, i + 1].map(|r| &histogram[r * BINS..(r + 1) * BINS]);
        for j in 0..BINS {
            row[j] = above[j] + middle[j] + below[j];
        }
        for j in 1..BINS - 1 {
            let n = row[j - 1] + row[j] + row[j + 1];
            if n > best.0 {
                best = (n, i * BINS + j);
            }
        }
    }
    let (n, k) = best;
    (n > 0).then(|| {
        let centre = |i: usize| (i as f32 + 0.5) / BINS as f32;
        ([centre(k / BINS), centre(k % BINS)], n)
    })
}

/// Pixels sampled per row and column when the table is estimated.
const STRIDE: usize = 3;

/// The estimate's buffers, kept between frames: the sample's red, blue and
/// brightness (r + g + b), then its chromaticities; their bins; and the red
/// and blue chromaticities, as bits, of the sample near the mode.
#[derive(Default)]
pub struct Sample {
    reds: Vec<f32>,
    blues: Vec<f32>,
    sums: Vec<u32>,
    bins: Vec<u32>,
    histogram: Vec<u32>,
    near: [Vec<u32>; 2],
}

impl TableModel {
    /// The table of `image`: the chromaticity mode of a sample of its pixels,
    /// its spread over the pixels within 0.05 of it, the brightness of those
    /// (`sample`: the buffers, kept from frame to frame). Each loop reads and
    /// writes slices, not the buffers, as `keep`.
    pub fn estimate(image: &RgbImage, sample: &mut Sample) -> Option<TableModel> {
        let w = image.width() as usize;
        let Sample {
            reds,
            blues,
            sums,
            bins,
            histogram,
            near: [near_reds, near_blues],
        } = sample;
        let rows = image.as_raw().chunks_exact(3 * w).step_by(STRIDE);
        let most = rows.len() * w.div_ceil(STRIDE);
        let pixels = rows.flat_map(|row| row.chunks(3 * STRIDE));
        let n = keep(pixels, most, |sum| sum >= DARK, [reds, blues], sums);
        // As `chroma_of` (the brightness as an i32 first: it converts eight
        // at a time), with the bins, in a loop the compiler vectorises.
        bins.resize(n, 0);
        for (((r, b), &sum), bin_of) in reds
            .iter_mut()
            .zip(blues.iter_mut())
            .zip(&*sums)
            .zip(&mut *bins)
        {
            let s = sum as i32 as f32;
            (*r, *b) = (*r / s, *b / s);
            *bin_of = (bin(*r) * BINS + bin(*b)) as u32;
        }
        count(bins, BINS * BINS, histogram);
        let (centre, _) = mode(histogram)?;
        // The sample near the mode, as bits, and its brightnesses in place.
        for buffer in [&mut *near_reds, &mut *near_blues] {
            buffer.resize(n, 0);
        }
        let mut kept = 0;
        let (nr, nb, s_) = (&mut near_reds[..], &mut near_blues[..], &mut sums[..]);
        for (k, (&r, &b)) in reds.iter().zip(&*blues).enumerate() {
            (nr[kept], nb[kept], s_[kept]) = (r.to_bits(), b.to_bits(), s_[k]);
            kept +=
                ((r - centre[0]).abs() < 0.05) as usize & ((b - centre[1]).abs() < 0.05) as usize;
        }
        for buffer in [&mut *near_reds, &mut *near_blues] {
            buffer.truncate(kept);
        }
        sums.truncate(kept);
        // The medians, then the deviations from them in the same buffers
        // (the bins, counted, make room for `median`'s work).
        let mut chroma = [0.0; 2];
        let mut spread = [0.0; 2];
        for (k, keys) in [near_reds, near_blues].into_iter().enumerate() {
            chroma[k] = median(keys, bins);
            for v in keys.iter_mut() {
                *v = (f32::from_bits(*v) - chroma[k]).abs().to_bits();
            }
            spread[k] = 1.4826 * median(keys, bins);
        }
        // The brightnesses are whole numbers: their order statistics by counting.
        let mut counts = [0u32; 3 * 255 + 1];
        for &sum in sums.iter() {
            counts[sum as usize] += 1;
        }
        let last = sums.len() as f64 - 1.0;
        let at = |q: f64| {
            let k = (last * q) as usize;
            let mut seen = 0usize;
            (k < sums.len()).then(|| {
                counts
                    .iter()
                    .position(|&n| {
                        seen += n as usize;
                        seen > k
                    })
                    .expect("k within the counts") as f32
            })
        };
        let brightness = [at(0.5)?, at(0.95)?];
        Some(TableModel::new(chroma, spread, brightness))
    }

    fn new(chroma: [f32; 2], spread: [f32; 2], brightness: [f32; 2]) -> TableModel {
        TableModel {
            chroma,
            spread,
            brightness,
            reach: [0, 1].map(|k| SPREADS * spread[k] + FLOOR),
            brightest: BRIGHTER * brightness[1],
        }
    }

    /// Whether the table explains a pixel: its chromaticity within the
    /// grain's spread (wider the darker the pixel: noise) and not far
    /// brighter than the table's brightest.
    pub fn explains(&self, p: [u8; 3]) -> bool {
        let Some((c, sum)) = chroma_of(p) else {
            return true;
        };
        if sum as f32 > self.brightest {
            return false;
        }
        let noise = NOISE / sum as f32;
        let d = |k: usize| (c[k] - self.chroma[k]).abs() / (self.reach[k] + noise);
        hypot(d(0), d(1)) <= 1.0
    }

    /// `explains` for a frame's every pixel, worked out per brightness, into
    /// the table of an earlier frame (no allocation).
    pub fn explained(&self, explained: &mut Explained) {
        let Explained {
            blues,
            written,
            spans,
            terms,
        } = explained;
        // The rows darker than `DARK` take every blue, as made; of the
        // others, only what the last frame wrote is cleared.
        let rows = blues.chunks_exact_mut(256).zip(written.iter_mut());
        for (sum, (row, written)) in (0u32..).zip(rows).skip(DARK as usize) {
            row[written.red as usize..(written.red + written.reds) as usize].fill(NO_BLUE);
            spans.clear();
            let run = self.runs(sum, spans, terms);
            let reds = run.red as usize..(run.red + run.reds) as usize;
            for (to, &[low, high]) in row[reds].iter_mut().zip(&spans[run.at as usize..]) {
                *to = low as u16 | (high as u16) << 8;
            }
            *written = run;
        }
    }

    /// The light's colour as gains per channel (brightness kept): the mode
    /// of the chromaticity of the bright pixels the table does not explain
    /// (the white cup's), when there are enough of them and it is nearly
    /// grey; none otherwise. `open`: the positions of the pixels of `rgb`
    /// (a frame) the table does not explain; `sample`: the estimate's
    /// buffers. In passes the compiler vectorises, as `estimate`.
    pub fn white_point(&self, rgb: &[u8], open: &[u32], sample: &mut Sample) -> Option<[f32; 3]> {
        let Sample {
            reds,
            blues,
            sums,
            bins,
            histogram,
            ..
        } = sample;
        // The bright ones first: that needs no division.
        let darkest = WHITE_BRIGHTNESS * self.brightness[0];
        let pixels = open
            .iter()
            .map(|&k| &rgb[3 * k as usize..3 * k as usize + 3]);
        let bright = |sum: u32| ((sum as f32) >= darkest) & (sum >= DARK);
        let n = keep(pixels, open.len(), bright, [reds, blues], sums);
        // Only colours a camera's white balance could make of white (not a
        // cube's top, however bright) are binned; the others go to a bin
        // past the histogram's.
        let none = (BINS * BINS) as u32;
        bins.resize(n, 0);
        for (((&r, &b), &sum), bin_of) in reds.iter().zip(&*blues).zip(&*sums).zip(&mut *bins) {
            let s = sum as i32 as f32;
            let c = [r / s, b / s];
            let off = hypot(c[0] - self.chroma[0], c[1] - self.chroma[1]);
            let white = (off >= WHITE_OFF_TABLE) & of_white(gains(c));
            *bin_of = if white {
                (bin(c[0]) * BINS + bin(c[1])) as u32
            } else {
                none
            };
        }
        count(bins, BINS * BINS + 1, histogram);
        let (c, n) = mode(&histogram[..BINS * BINS])?;
        (n >= MIN_WHITE).then_some(gains_of(c)?)
    }
}

/// The pixels `TableModel::explains` takes, by their brightness r + g + b:
/// at one brightness the test is a distance from the table's chromaticity
/// along red and along blue, each growing either side of its least, so it
/// takes a run of reds and, for each, a run of blues. Each brightness's runs
/// are found with the test itself, so the same pixels are taken, to the
/// bit, for a look-up each.
pub struct Explained {
    /// Per brightness and red, `(r + g + b) << 8 | r`, the blues taken: the
    /// lowest, and the highest << 8 (none: `NO_BLUE`). Two more entries: room
    /// to read the last as four bytes (`unexplained_avx2`).
    blues: Box<[u16; BLUES]>,
    /// Per brightness, the reds its row was last written at.
    written: Vec<Row>,
    /// One brightness's runs of blues while they are found, and its blues' terms.
    spans: Vec<[u8; 2]>,
    terms: Vec<f64>,
}

/// A brightness and red a row each.
const BLUES: usize = (3 * 255 + 1) * 256 + 2;
/// No blue (the lowest above the highest), and every blue.
const NO_BLUE: u16 = 1;
const EVERY_BLUE: u16 = 0xff00;

impl Default for Explained {
    fn default() -> Explained {
        let mut blues: Box<[u16; BLUES]> = vec![NO_BLUE; BLUES]
            .into_boxed_slice()
            .try_into()
            .expect("BLUES entries");
        blues[..DARK as usize * 256].fill(EVERY_BLUE);
        Explained {
            blues,
            written: vec![Row::default(); 3 * 255 + 1],
            spans: Vec::new(),
            terms: Vec::new(),
        }
    }
}

/// One brightness's runs (`TableModel::runs`).
#[derive(Debug, Clone, Copy, Default)]
struct Row {
    /// The lowest red taken, how many reds from it, where their blues start in `spans`.
    red: u16,
    reds: u16,
    at: u32,
}

impl Explained {
    /// `TableModel::explains(p)`, without a branch on the pixel (a frame's
    /// pixels take both ways unpredictably).
    #[inline]
    pub fn explains(&self, p: [u8; 3]) -> bool {
        let sum = p[0] as usize + p[1] as usize + p[2] as usize;
        let blues = self.blues[sum << 8 | p[0] as usize];
        ((blues & 0xff) as u8 <= p[2]) & (p[2] <= (blues >> 8) as u8)
    }

    /// The positions of the pixels of `rgb` the table does not explain, added
    /// to `open`.
    pub fn unexplained(&self, rgb: &[u8], open: &mut Vec<u32>) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            return unsafe { self.unexplained_avx2(rgb, open) };
        }
        self.unexplained_portable(rgb, open);
    }

    /// `unexplained`, a pixel at a time: no branch on the pixel.
    fn unexplained_portable(&self, rgb: &[u8], open: &mut Vec<u32>) {
        for (first, pixels) in (0u32..).step_by(64).zip(rgb.chunks(3 * 64)) {
            push_bits(first, self.unexplained_bits(pixels, 0), open);
        }
    }

    /// A bit a pixel of `pixels` (64 or fewer) from the `from`-th on, set
    /// when the table does not explain it.
    fn unexplained_bits(&self, pixels: &[u8], from: usize) -> u64 {
        let mut unexplained = 0u64;
        for (bit, p) in pixels.chunks_exact(3).enumerate().skip(from) {
            unexplained |= (!self.explains([p[0], p[1], p[2]]) as u64) << bit;
        }
        unexplained
    }

    /// `unexplained_portable` eight pixels at a time: the same look-up, gathered.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn unexplained_avx2(&self, rgb: &[u8], open: &mut Vec<u32>) {
        use std::arch::x86_64::*;
        // Eight pixels' bytes 0..16 in the low lane, 8..24 in the high one:
        // each channel's byte of pixels 0..4 and 4..8 into a u32 each.
        let [reds, greens, blues] = [0i8, 1, 2].map(|c| -> [i8; 32] {
            std::array::from_fn(|k| {
                let (lane, byte) = (k / 16, k % 16);
                let first = if lane == 0 { 0 } else { 4 };
                if byte % 4 == 0 {
                    first + 3 * (byte / 4) as i8 + c
                } else {
                    -1
                }
            })
        });
        let reds = _mm256_loadu_si256(reds.as_ptr().cast());
        let greens = _mm256_loadu_si256(greens.as_ptr().cast());
        let blues = _mm256_loadu_si256(blues.as_ptr().cast());
        let low_byte = _mm256_set1_epi32(0xff);
        let table = self.blues.as_ptr().cast::<i32>();
        for (first, pixels) in (0u32..).step_by(64).zip(rgb.chunks(3 * 64)) {
            let groups = pixels.len() / 24;
            let mut unexplained = 0u64;
            for g in 0..groups {
                let p = pixels.as_ptr().add(24 * g);
                let bytes =
                    _mm256_set_m128i(_mm_loadu_si128(p.add(8).cast()), _mm_loadu_si128(p.cast()));
                let r = _mm256_shuffle_epi8(bytes, reds);
                let b = _mm256_shuffle_epi8(bytes, blues);
                let sum =
                    _mm256_add_epi32(_mm256_add_epi32(r, _mm256_shuffle_epi8(bytes, greens)), b);
                let index = _mm256_or_si256(_mm256_slli_epi32::<8>(sum), r);
                // Two entries from the index's on: the low one is its.
                let taken = _mm256_i32gather_epi32::<2>(table, index);
                let low = _mm256_and_si256(taken, low_byte);
                let high = _mm256_and_si256(_mm256_srli_epi32::<8>(taken), low_byte);
                let outside =
                    _mm256_or_si256(_mm256_cmpgt_epi32(low, b), _mm256_cmpgt_epi32(b, high));
                let bits = _mm256_movemask_ps(_mm256_castsi256_ps(outside)) as u64;
                unexplained |= bits << (8 * g);
            }
            unexplained |= self.unexplained_bits(pixels, 8 * groups);
            push_bits(first, unexplained, open);
        }
    }
}

/// The positions of the bits set in `bits`, from `first` on.
#[inline]
fn push_bits(first: u32, mut bits: u64, open: &mut Vec<u32>) {
    while bits != 0 {
        open.push(first + bits.trailing_zeros());
        bits &= bits - 1;
    }
}

impl TableModel {
    /// The runs at brightness `sum` (their blues added to `spans`), as
    /// `explains` computes its test.
    fn runs(&self, sum: u32, spans: &mut Vec<[u8; 2]>, terms: &mut Vec<f64>) -> Row {
        let m = self;
        let s = sum as f32;
        let none = Row::default();
        if s > m.brightest {
            return none;
        }
        let noise = NOISE / s;
        let top = sum.min(255);
        // One channel's share of the distance, squared as `hypot` squares it.
        let term = |v: u32, k: usize| {
            let d = ((v as f32 / s - m.chroma[k]).abs() / (m.reach[k] + noise)) as f64;
            d * d
        };
        let takes = |a: f64, b: f64| a + b <= TAKEN;
        // The least is next to where the chromaticity passes the table's.
        let least = |k: usize| {
            let past = |v: u32| v as f32 / s - m.chroma[k] > 0.0;
            let mut v = ((m.chroma[k] * s) as u32).min(top);
            while v > 0 && past(v) {
                v -= 1;
            }
            while v < top && !past(v + 1) {
                v += 1;
            }
            if v < top && term(v + 1, k) < term(v, k) {
                v + 1
            } else {
                v
            }
        };
        let (red, blue) = (least(0), least(1));
        let nearest_blue = term(blue, 1);
        if !takes(term(red, 0), nearest_blue) {
            return none;
        }
        // The reds taken with the nearest blue, and each one's blues: fewer
        // the farther the red.
        let mut low_red = red;
        while low_red > 0 && takes(term(low_red - 1, 0), nearest_blue) {
            low_red -= 1;
        }
        let mut high_red = red;
        while high_red < top && takes(term(high_red + 1, 0), nearest_blue) {
            high_red += 1;
        }
        let at = spans.len();
        spans.resize(at + (high_red - low_red + 1) as usize, [0, 0]);
        let (mut low, mut high) = (blue, blue);
        let nearest = term(red, 0);
        while low > 0 && takes(nearest, term(low - 1, 1)) {
            low -= 1;
        }
        while high < top && takes(nearest, term(high + 1, 1)) {
            high += 1;
        }
        // Every red's run lies within the nearest red's.
        let blues = terms;
        blues.clear();
        blues.extend((low..=high).map(|b| term(b, 1)));
        let blue_term = |b: u32| blues[(b - low) as usize];
        // From the nearest red outwards, each red's blues within the last's.
        let mut narrow = |r: u32, [low, high]: &mut [u32; 2]| {
            let a = term(r, 0);
            while !takes(a, blue_term(*low)) {
                *low += 1;
            }
            while !takes(a, blue_term(*high)) {
                *high -= 1;
            }
            spans[at + (r - low_red) as usize] = [*low as u8, *high as u8];
        };
        let mut within = [low, high];
        for r in red..=high_red {
            narrow(r, &mut within);
        }
        let mut within = [low, high];
        for r in (low_red..red).rev() {
            narrow(r, &mut within);
        }
        Row {
            red: low_red as u16,
            reds: (high_red - low_red + 1) as u16,
            at: at as u32,
        }
    }
}

/// The largest square that `hypot` takes to at most 1: the f64 whose square
/// root, rounded to f32, is 1.0 (sqrt and the rounding keep order, so a sum
/// of squares is taken exactly when it is at most this).
const TAKEN: f64 = f64::from_bits(0x3ff0_0000_2000_0011);

/// `a.hypot(b)` as glibc's `hypotf` computes it (the square root of the
/// sum in f64, rounded once to f32; the same to the bit on 2e8 random
/// pairs), inlined: the call was an eighth of a frame's time.
fn hypot(a: f32, b: f32) -> f32 {
    let (a, b) = (a as f64, b as f64);
    (a * a + b * b).sqrt() as f32
}

/// The gains that make a chromaticity grey, when a camera's white balance
/// could have made it of white (each gain within `MIN_WHITE_GAIN` and its inverse).
fn gains_of(c: [f32; 2]) -> Option<[f32; 3]> {
    let gains = gains(c);
    of_white(gains).then_some(gains)
}

/// The gains that make a chromaticity grey.
fn gains(c: [f32; 2]) -> [f32; 3] {
    let white = [c[0], 1.0 - c[0] - c[1], c[1]];
    white.map(|w| 1.0 / (3.0 * w.max(1e-3)))
}

/// Whether a camera's white balance could have made of white the colour
/// these gains make grey: each within `MIN_WHITE_GAIN` and its inverse.
fn of_white(gains: [f32; 3]) -> bool {
    let within = |g: f32| (MIN_WHITE_GAIN <= g) as u8 & (g <= 1.0 / MIN_WHITE_GAIN) as u8;
    within(gains[0]) & within(gains[1]) & within(gains[2]) == 1
}

/// A pixel is the table's within this many spreads of its chromaticity...
const SPREADS: f32 = 3.5;
/// ...plus this much (the spread of a plain table is next to none)...
const FLOOR: f32 = 0.012;
/// ...plus this over its brightness (sensor noise moves a dark pixel's
/// chromaticity more).
const NOISE: f32 = 3.0;
/// Brighter than this times the table's 95th percentile is not the table (a
/// top the sheen paled to the wood's chromaticity; 1.1-1.15 kept most
/// on both the hard and the field tuning set, 1.0 took the grain for cubes).
const BRIGHTER: f32 = 1.15;
/// The white is at least this far from the table's chromaticity (the
/// grain's darker bands lie just outside the table's spread).
const WHITE_OFF_TABLE: f32 = 0.03;
/// The white point needs this many pixels (of a sample) behind it...
const MIN_WHITE: u32 = 600;
/// ...and gains within this and its inverse (a cast stronger than any camera's is no white).
const MIN_WHITE_GAIN: f32 = 0.65;
/// The white's pixels are at least this share of the table's median
/// brightness (a pale table can outshine the cup's shaded inside).
const WHITE_BRIGHTNESS: f32 = 0.6;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::{field, render};

    /// `gather` eight at a time is `gather` one at a time.
    #[test]
    fn the_avx2_gathering_is_the_portable_one() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        for n in [0, 7, 8, 9, 1000, 1003] {
            let keys: Vec<u32> = (0..n).map(|_| rng.gen_range(0..100u32)).collect();
            for bounds in [[20, 40], [0, 99], [50, 49], [100, 200]] {
                let mut fast = vec![0; n + 8];
                let mut slow = vec![0; n + 8];
                let counts = gather(&keys, bounds, &mut fast);
                let expected = gather_portable(&keys, bounds, &mut slow, (0, 0));
                assert_eq!(counts, expected, "n {n}, {bounds:?}");
                assert_eq!(fast[..counts.0], slow[..counts.0], "n {n}, {bounds:?}");
            }
        }
    }

    /// `median` is the sorted keys' middle: by the sample's bounds, and
    /// where the sample is far from the whole (every 16th key the largest).
    #[test]
    fn the_median_is_the_sorted_middle_whatever_the_sample() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut between = Vec::new();
        for n in [0, 1, 2, 63, 64 * SPARSE - 1, 64 * SPARSE, 5000, 25_001] {
            let uniform: Vec<u32> = (0..n)
                .map(|_| rng.gen_range(0.2f32..0.4).to_bits())
                .collect();
            let few: Vec<u32> = (0..n).map(|_| rng.gen_range(0..3u32)).collect();
            let skewed: Vec<u32> = (0..n)
                .map(|k| {
                    if k % SPARSE == 0 {
                        u32::MAX >> 2
                    } else {
                        k as u32
                    }
                })
                .collect();
            for keys in [uniform, few, skewed] {
                let mut sorted = keys.clone();
                sorted.sort_unstable();
                let expected = sorted.get(n / 2).map_or(0.0, |&k| f32::from_bits(k));
                assert_eq!(
                    median(&keys, &mut between).to_bits(),
                    expected.to_bits(),
                    "n {n}"
                );
            }
        }
    }

    #[test]
    fn taken_is_the_largest_square_hypot_takes() {
        let hypot_takes = |x: f64| (x.sqrt() as f32) <= 1.0;
        assert!(hypot_takes(TAKEN));
        assert!(!hypot_takes(f64::from_bits(TAKEN.to_bits() + 1)));
    }

    #[test]
    fn the_runs_by_brightness_take_every_colour_the_test_takes() {
        // Every 24-bit colour, for the table models of a field frame and a hard render.
        let frames = [
            field::field(7).image,
            render::hard(3, render::Effects::random(3, &render::Effect::ALL)).image,
        ];
        let colour = |k: u32| [(k >> 16) as u8, (k >> 8) as u8, k as u8];
        let every_colour: Vec<u8> = (0..1u32 << 24).flat_map(colour).collect();
        // One table for both: the second frame's is written over the first's.
        let mut explained = Explained::default();
        for image in &frames {
            let model = TableModel::estimate(image, &mut Sample::default()).expect("a table");
            model.explained(&mut explained);
            let mut taken = 0usize;
            let mut not_taken = Vec::new();
            for k in 0..1u32 << 24 {
                let p = colour(k);
                let by_runs = explained.explains(p);
                assert_eq!(by_runs, model.explains(p), "{p:?} of {model:?}");
                taken += by_runs as usize;
                if !by_runs {
                    not_taken.push(k);
                }
            }
            assert!(taken > 1000, "{taken} colours taken");
            // A frame of every colour, eight pixels at a time where the CPU can.
            let mut open = Vec::new();
            explained.unexplained(&every_colour, &mut open);
            assert!(open == not_taken, "unexplained differs from explains");
            open.clear();
            explained.unexplained_portable(&every_colour, &mut open);
            assert!(
                open == not_taken,
                "unexplained_portable differs from explains"
            );
        }
    }
}
