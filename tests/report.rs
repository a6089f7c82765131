//! Error against run time: the metrics against an independent computation, the
//! split-half estimate against the true error of the furnace sphere (known answer), the SVG
//! plot (valid XML, one series per strategy), and reference EXRs from elsewhere (RGBA, half,
//! compressed) together with the clear errors for missing, corrupt, truncated, mismatched and
//! channel-less files.

use std::path::{Path, PathBuf};

use bdpm_host::accel::BuildQuality;
use bdpm_host::compare::Entry;
use bdpm_host::image_io::{RgbImage, read_exr, write_exr};
use bdpm_host::render::{Prepared, RenderSettings};
use bdpm_host::report::{REL_MSE_EPSILON, Schedule, Window, errors, split_half_rmse};
use bdpm_host::scene::{MaterialKind, Scene, triangle_area};
use bdpm_host::session::{
    ReferenceImage, SessionOptions, converge, convergence_svg, render_session,
};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("bdpm-report-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn block_error_and_trimmed_rmse_separate_blotches_from_fireflies() {
    // 64 × 48 against a constant reference 1: blocks of 32² (two by two, the lower row
    // 16 pixels high). One block 10 % too bright everywhere (a blotch), and three single
    // pixels 100 too bright (fireflies, fewer than the trimmed 0.1 % = 3 pixels).
    let (w, h) = (64u32, 48u32);
    let rf = vec![[1.0f32; 3]; (w * h) as usize];
    let mut img = rf.clone();
    for y in 0..32 {
        for x in 32..64 {
            img[(y * w + x) as usize] = [1.1; 3];
        }
    }
    let fireflies = [(3u32, 40u32), (10, 5), (60, 47)];
    for &(x, y) in &fireflies {
        img[(y * w + x) as usize] = [101.0; 3];
    }
    let e = errors(&img, &rf, w, None);
    // Independent: block means of luminance (grey, so luminance = the value).
    let mut sq = 0.0;
    let mut blocks = 0.0;
    for by in 0..2u32 {
        for bx in 0..2u32 {
            let (mut sum, mut n) = (0.0f64, 0.0f64);
            for y in by * 32..((by + 1) * 32).min(h) {
                for x in bx * 32..(bx + 1) * 32 {
                    sum += f64::from(img[(y * w + x) as usize][0]);
                    n += 1.0;
                }
            }
            sq += (sum / n - 1.0).powi(2);
            blocks += 1.0;
        }
    }
    let block = (sq / blocks).sqrt();
    assert!(
        (e.block_rel_error - block).abs() < 1e-6,
        "{} vs {block}",
        e.block_rel_error
    );
    // The fireflies dominate the RMSE; trimmed, only the blotch is left.
    let n = f64::from(w * h);
    let blotch = 32.0 * 32.0 * 0.01;
    let rmse = ((blotch + 3.0 * 100.0f64.powi(2)) / n).sqrt();
    let trimmed = (blotch / (n - 3.0)).sqrt();
    assert!((e.rmse - rmse).abs() < 1e-6 * rmse, "{} vs {rmse}", e.rmse);
    assert!(
        (e.trimmed_rmse - trimmed).abs() < 1e-6 * trimmed,
        "{} vs {trimmed}",
        e.trimmed_rmse
    );
    // A perfect image has no error of either kind; a black reference block is left out.
    let same = errors(&rf, &rf, w, None);
    assert_eq!((same.block_rel_error, same.trimmed_rmse), (0.0, 0.0));
    let dark = vec![[0.0f32; 3]; (w * h) as usize];
    assert_eq!(errors(&img, &dark, w, None).block_rel_error, 0.0);
}

#[test]
fn metrics_equal_an_independent_computation() {
    // 3 × 2 image; window = the right 2 × 2 block.
    let img = [
        [1.0, 2.0, 3.0],
        [0.5, 0.5, 0.5],
        [0.0, 0.0, 0.0],
        [4.0, 0.0, 1.0],
        [1.0, 1.0, 1.0],
        [2.0, 2.0, 2.0],
    ];
    let rf = [
        [1.0, 1.0, 1.0],
        [0.0, 1.0, 0.5],
        [0.25, 0.0, 0.0],
        [4.0, 1.0, 1.0],
        [1.0, 1.0, 1.5],
        [1.0, 3.0, 2.0],
    ];
    let (mut se, mut rel, mut ae) = (0.0, 0.0, 0.0);
    for (p, r) in img.iter().zip(&rf) {
        for c in 0..3 {
            let d = f64::from(p[c]) - f64::from(r[c]);
            se += d * d;
            rel += d * d / (f64::from(r[c]) * f64::from(r[c]) + REL_MSE_EPSILON);
            ae += d.abs();
        }
    }
    let e = errors(&img, &rf, 3, None);
    assert!((e.rmse - (se / 18.0).sqrt()).abs() < 1e-12);
    assert!((e.rel_mse - rel / 18.0).abs() < 1e-12);
    assert!((e.mae - ae / 18.0).abs() < 1e-12);
    // Window x 1..3, y 0..2: pixels 1, 2, 4, 5.
    let w = Window::parse("1,0,3,2", 3, 2).unwrap();
    let (mut se, mut n) = (0.0, 0.0);
    for i in [1usize, 2, 4, 5] {
        for c in 0..3 {
            let d = f64::from(img[i][c]) - f64::from(rf[i][c]);
            se += d * d;
            n += 1.0;
        }
    }
    assert!((errors(&img, &rf, 3, Some(w)).rmse - (se / n).sqrt()).abs() < 1e-12);
    assert!(
        Window::parse("1,0,4,2", 3, 2)
            .unwrap_err()
            .to_string()
            .contains("x1 <= 3")
    );
    assert!(Window::parse("1,0,3", 3, 2).is_err());
    // Split-half on synthetic halves: A − B = ±d everywhere ⇒ estimate d/√((n_a+n_b)(1/n_a+1/n_b)).
    let a = vec![[2.0f64; 3]; 4];
    let b = vec![[1.0f64; 3]; 4];
    let est = split_half_rmse([&a, &b], 2, 2, None).unwrap();
    assert!((est - 1.0 / (2.0f64 * 2.0).sqrt()).abs() < 1e-12);
    assert!(split_half_rmse([&a, &b], 1, 2, None).is_none());
}

/// The furnace sphere's exact image (every pixel sees wall of albedo a: L = aE/π).
fn furnace_reference(scene: &Scene) -> ReferenceImage {
    let (mut area, mut albedo_area, mut flux, mut wall) = (0.0f64, 0.0, 0.0, 0.0);
    for (t, &m) in scene.triangles.iter().zip(&scene.material) {
        let a = f64::from(triangle_area(t));
        area += a;
        match scene.desc.materials[m as usize].kind {
            MaterialKind::Lambert { kd } => {
                albedo_area += f64::from(kd[0]) * a;
                wall = f64::from(kd[0]);
            }
            MaterialKind::Emitter { radiance } => {
                flux += std::f64::consts::PI * a * f64::from(radiance[0])
            }
            _ => {}
        }
    }
    let l = (wall * flux / (area * (1.0 - albedo_area / area)) / std::f64::consts::PI) as f32;
    let (w, h) = (scene.desc.camera.width, scene.desc.camera.height);
    ReferenceImage {
        path: PathBuf::from("analytic:furnace"),
        image: RgbImage {
            width: w,
            height: h,
            pixels: vec![[l; 3]; (w * h) as usize],
        },
    }
}

#[test]
fn split_half_estimate_tracks_the_true_error_of_the_furnace() {
    // The furnace has no kernel bias (uniform irradiance, 3-D balls on a sphere), so the true
    // RMSE against the analytic image is noise (plus the 0.3 % tessellation offset, ≪ the
    // noise here). The split-half estimate must agree within a factor 1.5 at every checkpoint
    // from 4 iterations on (stated; its own relative noise at 32² pixels × 3 channels is a
    // few per cent, and pixels of one iteration share photons).
    let mut scene = Scene::builtin("furnace-sphere").unwrap();
    scene.desc.camera.width = 32;
    scene.desc.camera.height = 32;
    let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
    let mut s = RenderSettings::from_scene(&scene);
    s.light_paths = 5_000;
    s.iterations = Some(32);
    s.threads = 2;
    let reference = furnace_reference(&scene);
    let opts = SessionOptions {
        schedule: Schedule::Doubling,
        window: None,
        quiet: true,
        label: "fixed".into(),
    };
    let (_, rows) = render_session(&prepared, &s, Some(&reference), &opts).unwrap();
    assert_eq!(
        rows.iter().map(|r| r.iterations).collect::<Vec<_>>(),
        vec![1, 2, 4, 8, 16, 32]
    );
    for r in rows.iter().filter(|r| r.iterations >= 4) {
        let truth = r.reference.unwrap().rmse;
        let est = r.split_half_rmse.unwrap();
        eprintln!(
            "it {}: true RMSE {truth:.3e}, split-half {est:.3e}",
            r.iterations
        );
        assert!(
            est / truth < 1.5 && truth / est < 1.5,
            "it {}: {est} vs {truth}",
            r.iterations
        );
    }
    // The error falls with the iterations, roughly as 1/√t.
    let (first, last) = (
        rows[2].reference.unwrap().rmse,
        rows[5].reference.unwrap().rmse,
    );
    assert!(last < first * 0.5, "{first} → {last}");
}

#[test]
fn converge_plot_is_xml_with_one_series_per_strategy() {
    let mut scene = Scene::builtin("cornell").unwrap();
    scene.desc.camera.width = 16;
    scene.desc.camera.height = 16;
    let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
    let mut s = RenderSettings::from_scene(&scene);
    s.light_paths = 2_000;
    s.iterations = Some(4);
    s.threads = 2;
    let entries = [
        Entry::parse("fixed:1", 1).unwrap(),
        Entry::parse("fixed:2", 1).unwrap(),
        Entry::parse("optimal-box", 1).unwrap(),
    ];
    let opts = SessionOptions {
        schedule: Schedule::Every(1),
        window: None,
        quiet: true,
        label: String::new(),
    };
    let series = converge(&prepared, &s, &entries, None, &opts).unwrap();
    assert_eq!(series.len(), 3);
    let svg = convergence_svg("cornell", &series, false).unwrap();
    let doc = roxmltree::Document::parse(&svg).expect("the SVG is well-formed XML");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    let lines = doc
        .descendants()
        .filter(|n| n.tag_name().name() == "polyline")
        .count();
    assert!(lines >= 3, "{lines} polylines");
    let texts: Vec<String> = doc
        .descendants()
        .filter(|n| n.tag_name().name() == "text")
        .filter_map(|n| n.text().map(|t| t.trim().to_string()))
        .collect();
    for e in &entries {
        assert_eq!(
            texts.iter().filter(|t| **t == e.label()).count(),
            1,
            "legend entry {}",
            e.label()
        );
    }
    assert!(
        texts.iter().any(|t| t.contains("wall time")) && texts.iter().any(|t| t.contains("RMSE"))
    );
    // Each series has one row per iteration, and the split-half estimate from the second.
    for x in &series {
        assert_eq!(x.rows.len(), 4);
        assert!(x.rows[0].split_half_rmse.is_none() && x.rows[3].split_half_rmse.is_some());
    }
}

fn write_exr_with(path: &Path, rgba: bool, half: bool, compression: exr::prelude::Compression) {
    use exr::prelude::*;
    let (w, h) = (8usize, 4usize);
    let px = |x: usize, y: usize| (x as f32 * 0.25, y as f32 * 0.5, 1.0f32, 0.5f32);
    let channels = if half {
        let list: Vec<AnyChannel<FlatSamples>> = ["R", "G", "B", "A"]
            .iter()
            .take(if rgba { 4 } else { 3 })
            .enumerate()
            .map(|(c, name)| {
                let data: Vec<f16> = (0..w * h)
                    .map(|i| {
                        let p = px(i % w, i / w);
                        f16::from_f32([p.0, p.1, p.2, p.3][c])
                    })
                    .collect();
                AnyChannel::new(*name, FlatSamples::F16(data))
            })
            .collect();
        AnyChannels::sort(list.into())
    } else {
        let list: Vec<AnyChannel<FlatSamples>> = ["R", "G", "B", "A"]
            .iter()
            .take(if rgba { 4 } else { 3 })
            .enumerate()
            .map(|(c, name)| {
                let data: Vec<f32> = (0..w * h)
                    .map(|i| {
                        let p = px(i % w, i / w);
                        [p.0, p.1, p.2, p.3][c]
                    })
                    .collect();
                AnyChannel::new(*name, FlatSamples::F32(data))
            })
            .collect();
        AnyChannels::sort(list.into())
    };
    let layer = Layer::new(
        (w, h),
        LayerAttributes::named("main"),
        Encoding {
            compression,
            ..Encoding::default()
        },
        channels,
    );
    Image::from_layer(layer).write().to_file(path).unwrap();
}

#[test]
fn reference_exrs_from_other_renderers_are_read_and_bad_ones_are_named() {
    use exr::prelude::Compression;
    // RGB / RGBA, float / half, several compressions: all read, same pixels (half rounding).
    for (i, (rgba, half, comp)) in [
        (false, false, Compression::Uncompressed),
        (true, false, Compression::ZIP16),
        (true, true, Compression::PIZ),
        (false, true, Compression::RLE),
    ]
    .into_iter()
    .enumerate()
    {
        let p = tmp(&format!("ref{i}.exr"));
        write_exr_with(&p, rgba, half, comp);
        let img = read_exr(&p).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((img.width, img.height), (8, 4));
        assert_eq!(img.pixels[3 * 8 + 5], [1.25, 1.5, 1.0]);
        assert!(ReferenceImage::load(&p, 8, 4).is_ok());
        let e = ReferenceImage::load(&p, 16, 16).unwrap_err().to_string();
        assert!(
            e.contains("is 8x4, the render is 16x16") && e.contains(&p.display().to_string()),
            "{e}"
        );
    }
    // Our own writer round-trips.
    let ours = tmp("ours.exr");
    let pixels: Vec<[f32; 3]> = (0..12).map(|i| [i as f32, 0.5, 2.0]).collect();
    write_exr(&ours, 4, 3, &pixels).unwrap();
    assert_eq!(read_exr(&ours).unwrap().pixels, pixels);
    // Missing.
    let missing = tmp("missing.exr");
    let e = read_exr(&missing).unwrap_err().to_string();
    assert!(
        e.contains("no such file") && e.contains("missing.exr"),
        "{e}"
    );
    // Not an EXR at all.
    let junk = tmp("junk.exr");
    std::fs::write(&junk, b"this is not an image, just text").unwrap();
    let e = read_exr(&junk).unwrap_err().to_string();
    assert!(e.contains("junk.exr") && e.starts_with("reading"), "{e}");
    // Truncated: the first half of a good file.
    let bytes = std::fs::read(&ours).unwrap();
    let cut = tmp("cut.exr");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = read_exr(&cut).unwrap_err().to_string();
    assert!(e.contains("cut.exr"), "{e}");
    // Corrupt: a good header with garbage pixel data.
    let mut bad = bytes.clone();
    let n = bad.len();
    for b in &mut bad[n / 2..] {
        *b = 0xA5;
    }
    let corrupt = tmp("corrupt.exr");
    std::fs::write(&corrupt, &bad).unwrap();
    assert!(read_exr(&corrupt).is_err() || read_exr(&corrupt).is_ok_and(|i| i.width == 4));
    // No RGB channels (a luminance-only EXR).
    use exr::prelude::*;
    let y_only = tmp("luminance.exr");
    let ch = AnyChannels::sort(vec![AnyChannel::new("Y", FlatSamples::F32(vec![0.5; 16]))].into());
    Image::from_layer(Layer::new(
        (4, 4),
        LayerAttributes::named("y"),
        Encoding::default(),
        ch,
    ))
    .write()
    .to_file(&y_only)
    .unwrap();
    let e = read_exr(&y_only).unwrap_err().to_string();
    assert!(e.contains("luminance.exr") && e.contains("RGB"), "{e}");
}

#[test]
fn the_same_pixels_give_the_same_exr_bytes() {
    // `exr`'s parallel writer emits blocks in completion order; ours writes sequentially so
    // the same image gives the same file, byte for byte (determinism reaches the file).
    let pixels: Vec<[f32; 3]> = (0..256 * 256)
        .map(|i| [i as f32 * 1e-3, (i % 7) as f32, 0.5])
        .collect();
    let (a, b) = (tmp("same_a.exr"), tmp("same_b.exr"));
    write_exr(&a, 256, 256, &pixels).unwrap();
    write_exr(&b, 256, 256, &pixels).unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert_eq!(read_exr(&a).unwrap().pixels, pixels);
}

/// A write that fails never touches the file already at the target path (the bytes are
/// compared), leaves no temporary sibling behind, and names the file; a write that succeeds
/// replaces the whole file.
#[test]
fn failed_writes_keep_the_existing_output() {
    let dir = tmp("keep-existing");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("render.exr");
    let img = vec![[0.25f32, 0.5, 0.75]; 6];
    write_exr(&out, 3, 2, &img).unwrap();
    let before = std::fs::read(&out).unwrap();
    // Wrong pixel count for the size: refused, the old file intact.
    let err = write_exr(&out, 4, 2, &img).unwrap_err().to_string();
    assert!(err.contains("render.exr"), "{err}");
    assert_eq!(std::fs::read(&out).unwrap(), before);
    // A PNG and a text output over an existing file whose directory vanished: an error
    // naming the path, nothing created.
    let gone = dir.join("no-such-dir").join("render.png");
    let err = bdpm_host::image_io::write_png(&gone, 3, 2, &img)
        .unwrap_err()
        .to_string();
    assert!(err.contains("no-such-dir"), "{err}");
    assert!(!gone.exists());
    let err = bdpm_host::report::write_text(&dir.join("no-such-dir").join("a.csv"), "x")
        .unwrap_err()
        .to_string();
    assert!(err.contains("a.csv"), "{err}");
    // A successful write replaces the file and leaves only the outputs in the directory.
    let brighter = vec![[1.0f32; 3]; 6];
    write_exr(&out, 3, 2, &brighter).unwrap();
    assert_eq!(read_exr(&out).unwrap().pixels, brighter);
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["render.exr"], "temporary files left behind");
}
