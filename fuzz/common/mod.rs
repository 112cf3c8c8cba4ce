//! Shared by the fuzz targets: the first 8 bytes choose a window (or none), the rest is the
//! file; every outcome must be `Ok` or a clean `Err`, never a panic, hang or huge allocation.

use noe::terrain::dem::{Grid, Window};

pub fn run(name: &str, data: &[u8], pad_to: Option<usize>) {
    if data.len() < 8 {
        return;
    }
    let (pick, file) = data.split_at(8);
    let mut bytes = file.to_vec();
    if let Some(n) = pad_to {
        // Readers whose size is fixed (SRTM): stretch or cut the input to that size, so the
        // decoder past the size check is reached.
        bytes.resize(n, 0);
    }
    let choose = |g: &Grid| -> noe::Result<Option<Window>> {
        if pick[0] & 1 == 0 {
            return Ok(None);
        }
        let at = |k: usize, n: usize| u16::from_le_bytes([pick[k], pick[k + 1]]) as usize % n.max(1);
        let (a, b) = (at(0, g.cols), at(2, g.cols));
        let (c, d) = (at(4, g.rows), at(6, g.rows));
        // Sometimes an inverted or empty window, which the reader must refuse cleanly.
        Ok(Some(Window { c0: a.min(b), c1: a.max(b) + (pick[1] & 1) as usize, r0: c.min(d), r1: c.max(d) + 1 }))
    };
    let _ = noe::terrain::dem::parse(std::path::Path::new(name), name, bytes, choose);
}
