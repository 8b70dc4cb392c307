//! Bad input: every case gets a one-line error naming the file, never a panic.

mod common;
use common::fixture;
use iblbake::input::load;
use iblbake::NonFinitePolicy::{Refuse, Replace};
use std::path::Path;

fn write_hdr(path: &Path, w: usize, h: usize, f: impl Fn(usize, usize) -> [f32; 3]) {
    let px: Vec<image::Rgb<f32>> = (0..w * h).map(|i| image::Rgb(f(i % w, i / w))).collect();
    let file = std::fs::File::create(path).unwrap();
    image::codecs::hdr::HdrEncoder::new(file)
        .encode(&px, w, h)
        .unwrap();
}

fn write_exr(
    path: &Path,
    w: usize,
    h: usize,
    compression: exr::prelude::Compression,
    f: impl Fn(usize, usize) -> [f32; 3] + Sync,
) {
    use exr::prelude::*;
    let ch = SpecificChannels::rgb(|p: Vec2<usize>| {
        let v = f(p.x(), p.y());
        (v[0], v[1], v[2])
    });
    let enc = Encoding {
        compression,
        ..Encoding::default()
    };
    Image::from_encoded_channels((w, h), enc, ch)
        .write()
        .to_file(path)
        .unwrap();
}

/// The error for `path`, checked to be one line that names the file.
fn error_of(path: &Path) -> String {
    let e = load(path, Refuse).expect_err("must fail").to_string();
    assert!(!e.contains('\n'), "not one line: {e}");
    let name = path.file_name().unwrap().to_str().unwrap();
    assert!(e.contains(name), "does not name {name}: {e}");
    e
}

#[test]
fn missing_file_directory_and_empty_file_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    assert!(error_of(&dir.path().join("absent.exr")).contains("cannot read"));
    let sub = dir.path().join("adir.exr");
    std::fs::create_dir(&sub).unwrap();
    assert!(error_of(&sub).contains("directory"));
    let empty = dir.path().join("empty.hdr");
    std::fs::write(&empty, b"").unwrap();
    assert!(error_of(&empty).contains("empty"));
}

#[test]
fn the_content_decides_the_format_not_the_extension() {
    let dir = tempfile::tempdir().unwrap();
    let misnamed = dir.path().join("studio.hdr");
    std::fs::copy(fixture("studio.exr"), &misnamed).unwrap();
    assert_eq!(load(&misnamed, Refuse).unwrap().env.width, 1024);
    // A PNG named .exr is read as the PNG it is: this one is truncated.
    let png = dir.path().join("picture.exr");
    std::fs::write(&png, b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR").unwrap();
    assert!(error_of(&png).contains("the PNG ends before its IEND chunk"));
    let gif = dir.path().join("picture.hdr");
    std::fs::write(&gif, b"GIF89a\x01\x00\x01\x00\x00\x00\x00").unwrap();
    assert!(error_of(&gif).contains("unknown signature"));
}

#[test]
fn radiance_hdr_files_load_within_rgbe_precision() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("grad.hdr");
    write_hdr(&p, 64, 32, |x, y| [x as f32 * 0.5, y as f32 + 0.25, 100.0]);
    let env = load(&p, Refuse).unwrap().env;
    assert_eq!((env.width, env.height), (64, 32));
    let got = env.pixels[5 * 64 + 7];
    for (g, w) in got.iter().zip([3.5, 5.25, 100.0]) {
        // RGBE shares one exponent: the quantum follows the largest channel (100).
        assert!((g - w).abs() <= 100.0 / 128.0, "{got:?}");
    }
}

#[test]
fn exr_without_rgb_channels_is_refused() {
    use exr::prelude::*;
    let dir = tempfile::tempdir().unwrap();
    for (name, chan) in [("alpha.exr", "A"), ("luma.exr", "Y")] {
        let p = dir.path().join(name);
        let ch = AnyChannels::sort(SmallVec::from_vec(vec![AnyChannel::new(
            chan,
            FlatSamples::F32(vec![1.0; 16]),
        )]));
        Image::from_layer(Layer::new(
            (4, 4),
            LayerAttributes::default(),
            Encoding::default(),
            ch,
        ))
        .write()
        .to_file(&p)
        .unwrap();
        let e = error_of(&p);
        assert!(e.contains("no R channel"), "{e}");
    }
}

#[test]
fn zero_and_absurd_sizes_are_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let zero = dir.path().join("zero.hdr");
    std::fs::write(&zero, b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 0 +X 0\n").unwrap();
    error_of(&zero);
    let huge = dir.path().join("huge.hdr");
    std::fs::write(
        &huge,
        b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 100000 +X 100000\n",
    )
    .unwrap();
    assert!(error_of(&huge).contains("more than"));
    // An EXR whose header claims 100000 x 100000.
    let small = dir.path().join("small.exr");
    write_exr(
        &small,
        4,
        4,
        exr::prelude::Compression::Uncompressed,
        |_, _| [1.0; 3],
    );
    let mut bytes = std::fs::read(&small).unwrap();
    for key in [&b"dataWindow\0box2i\0"[..], &b"displayWindow\0box2i\0"[..]] {
        let at = bytes.windows(key.len()).position(|w| w == key).unwrap() + key.len() + 4;
        bytes[at + 8..at + 12].copy_from_slice(&99_999i32.to_le_bytes());
        bytes[at + 12..at + 16].copy_from_slice(&99_999i32.to_le_bytes());
    }
    let huge = dir.path().join("huge.exr");
    std::fs::write(&huge, &bytes).unwrap();
    let e = error_of(&huge);
    assert!(e.contains("more than") || e.contains("bad OpenEXR"), "{e}");
}

#[test]
fn nonfinite_texels_are_refused_naming_the_first_pixel_or_replaced_on_request() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("nan.exr");
    write_exr(&p, 8, 4, exr::prelude::Compression::ZIP16, |x, y| {
        match (x, y) {
            (3, 2) => [1.0, f32::NAN, 1.0],
            (5, 3) => [f32::INFINITY, 1.0, 1.0],
            (1, 1) => [-0.5, 1.0, 1.0],
            _ => [1.0; 3],
        }
    });
    let e = error_of(&p);
    assert!(e.contains("col 3, row 2") && e.contains("channel 1"), "{e}");
    let l = load(&p, Replace).unwrap();
    assert_eq!(l.report.replaced_nonfinite, 2);
    assert_eq!(l.report.clamped_negative, 1);
    assert_eq!(l.env.pixels[2 * 8 + 3], [1.0, 0.0, 1.0]);
    assert_eq!(l.env.pixels[8 + 1], [0.0, 1.0, 1.0]);
}

/// Deterministic xorshift.
fn rng(seed: u64) -> impl FnMut() -> u64 {
    let mut s = seed | 1;
    move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    }
}

fn corrupt_variants(original: &[u8], count: usize, seed: u64) -> Vec<Vec<u8>> {
    let mut r = rng(seed);
    let mut out = Vec::new();
    for k in 0..count {
        let mut b = original.to_vec();
        match k % 3 {
            0 => b.truncate((r() as usize) % original.len()),
            1 => {
                for _ in 0..1 + r() % 8 {
                    let i = (r() as usize) % b.len();
                    b[i] ^= 1 << (r() % 8);
                }
            }
            _ => {
                // Damage the header, where sizes, offsets and channel lists live.
                let i = (r() as usize) % b.len().min(400);
                b[i] = r() as u8;
            }
        }
        out.push(b);
    }
    out
}

#[test]
fn hundreds_of_corrupted_hdr_and_exr_files_fail_cleanly_or_load() {
    let dir = tempfile::tempdir().unwrap();
    let hdr = dir.path().join("small.hdr");
    write_hdr(&hdr, 64, 32, |x, y| [x as f32, y as f32, 1.0]);
    let zip = dir.path().join("small_zip.exr");
    write_exr(&zip, 64, 32, exr::prelude::Compression::ZIP16, |x, y| {
        [x as f32, y as f32, 0.5]
    });
    let piz = dir.path().join("small_piz.exr");
    write_exr(&piz, 64, 32, exr::prelude::Compression::PIZ, |x, y| {
        [x as f32, y as f32, 0.5]
    });
    let mut sources = vec![
        (std::fs::read(&hdr).unwrap(), 150),
        (std::fs::read(&zip).unwrap(), 150),
        (std::fs::read(&piz).unwrap(), 150),
    ];
    sources.push((std::fs::read(fixture("studio.exr")).unwrap(), 30)); // DWAB
    let mut failed = 0;
    let mut total = 0;
    for (s, (bytes, n)) in sources.iter().enumerate() {
        for (k, v) in corrupt_variants(bytes, *n, 17 + s as u64)
            .into_iter()
            .enumerate()
        {
            let p = dir.path().join(format!("damaged_{s}_{k}.img"));
            std::fs::write(&p, &v).unwrap();
            total += 1;
            match load(&p, Replace) {
                Ok(l) => assert!(l.env.pixels.len() == l.env.width * l.env.height),
                Err(e) => {
                    failed += 1;
                    let e = e.to_string();
                    assert!(
                        !e.contains('\n') && e.contains(&format!("damaged_{s}_{k}.img")),
                        "{e}"
                    );
                }
            }
        }
    }
    assert_eq!(total, 480);
    assert!(
        failed > 100,
        "only {failed} of {total} variants were refused"
    );
}

#[test]
fn cli_reports_a_bad_input_in_one_line_without_panicking() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("truncated.exr");
    let b = std::fs::read(fixture("studio.exr")).unwrap();
    std::fs::write(&p, &b[..b.len() / 3]).unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_iblbake"))
        .args([
            "bake",
            p.to_str().unwrap(),
            "-o",
            dir.path().join("out").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("truncated.exr") && !err.contains("panicked"),
        "{err}"
    );
    assert!(!dir.path().join("out").join("bake.json").exists());
}
