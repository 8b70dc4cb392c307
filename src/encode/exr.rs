//! OpenEXR writing: a cube level is one `N x 6N` image (faces stacked top to bottom in
//! CONVENTIONS order), a 2D product one image; 32-bit float, ZIP-compressed, scan lines.

use crate::cube::Cube;
use crate::error::{Error, Result};
use exr::prelude::*;
use std::path::Path;

fn encoding() -> Encoding {
    Encoding {
        compression: Compression::ZIP16,
        blocks: Blocks::ScanLines,
        line_order: LineOrder::Increasing,
    }
}

/// Runs an exr writer into memory; `name` labels errors.
fn to_bytes(
    name: &Path,
    write: impl FnOnce(&mut std::io::Cursor<Vec<u8>>) -> exr::error::UnitResult,
) -> Result<Vec<u8>> {
    let mut out = std::io::Cursor::new(Vec::new());
    write(&mut out).map_err(|e| Error::Encode {
        path: name.to_path_buf(),
        reason: e.to_string(),
    })?;
    Ok(out.into_inner())
}

/// RGB texels of a `width x height` image, row-major, as EXR bytes.
pub fn encode_rgb(width: usize, height: usize, px: &[[f32; 3]], name: &Path) -> Result<Vec<u8>> {
    let channels = SpecificChannels::rgb(|p: Vec2<usize>| {
        let t = px[p.y() * width + p.x()];
        (t[0], t[1], t[2])
    });
    let image = Image::from_encoded_channels((width, height), encoding(), channels);
    to_bytes(name, |out| image.write().non_parallel().to_buffered(out))
}

/// One cube level as an `N x 6N` RGB image.
pub fn encode_cube_level(cube: &Cube, name: &Path) -> Result<Vec<u8>> {
    // Face-major texel order is exactly the N x 6N image's row-major order.
    encode_rgb(cube.size, 6 * cube.size, &cube.data, name)
}

/// One cube level as a horizontal cross `4N x 3N` (cmft/cmgen's layout, the empty cells 0).
pub fn encode_cube_cross(cube: &Cube, name: &Path) -> Result<Vec<u8>> {
    let n = cube.size;
    let cells = crate::input::layout::cross_cells(false);
    let mut px = vec![[0.0f32; 3]; 12 * n * n];
    for (f, &(cx, cy, _)) in cells.iter().enumerate() {
        for y in 0..n {
            for x in 0..n {
                px[(cy * n + y) * 4 * n + cx * n + x] = cube.texel(f, x, y);
            }
        }
    }
    encode_rgb(4 * n, 3 * n, &px, name)
}

/// Face `face` of a cube level as an `N x N` image.
pub fn encode_cube_face(cube: &Cube, face: usize, name: &Path) -> Result<Vec<u8>> {
    let n = cube.size;
    encode_rgb(n, n, &cube.data[face * n * n..(face + 1) * n * n], name)
}

/// A lat-long view of a cube level: `width x height`, each pixel the seamless bilinear
/// lookup of the level at the pixel centre's direction (CONVENTIONS mapping).
pub fn encode_latlong(cube: &Cube, width: usize, height: usize, name: &Path) -> Result<Vec<u8>> {
    let chain = crate::cube::SeamlessChain::new(std::slice::from_ref(cube));
    let px: Vec<[f32; 3]> = (0..width * height)
        .map(|i| {
            let d = crate::equirect::pixel_dir(width, height, i % width, i / width).as_vec3();
            chain.sample(d, 0.0).to_array()
        })
        .collect();
    encode_rgb(width, height, &px, name)
}

/// A `width x height` image of two channels, R and G.
pub fn encode_rg(width: usize, height: usize, data: &[[f32; 2]], name: &Path) -> Result<Vec<u8>> {
    let channels = SpecificChannels::build()
        .with_channel("R")
        .with_channel("G")
        .with_pixel_fn(|p: Vec2<usize>| {
            let t = data[p.y() * width + p.x()];
            (t[0], t[1])
        });
    let image = Image::from_encoded_channels((width, height), encoding(), channels);
    to_bytes(name, |out| image.write().non_parallel().to_buffered(out))
}
