//! Tone volumes as files: round trips, shipped assets, and every malformed-file kind.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};

use bevy_xtoon::volume::file::{
    Descriptor, SliceSource, load_sheet, load_slice_dir, load_slice_files,
};
use bevy_xtoon::volume::{
    MAX_VOLUME_DIMENSION, Preset, SliceLayout, ToneVolume, VolumeAddress, VolumeError, VolumeFault,
    VolumeFilter,
};
use image::{Rgba, RgbaImage};

/// A fresh, empty directory under the system temp dir, unique per call.
fn temp_dir(tag: &str) -> PathBuf {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!(
        "bevy_xtoon_volume_files_{}_{tag}_{n}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create temp dir");
    dir
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn write_png(path: &Path, width: u32, height: u32) {
    RgbaImage::from_fn(width, height, |x, y| Rgba([x as u8, y as u8, 7, 255]))
        .save(path)
        .expect("write test PNG");
}

fn write_text(path: &Path, text: &str) {
    std::fs::write(path, text).expect("write test file");
}

/// Loads `descriptor`, expecting an error naming `at_fault` (a file name).
fn expect_error(descriptor: &Path, at_fault: &str) -> VolumeError {
    let error = ToneVolume::load(descriptor).expect_err("malformed volume must not load");
    let path = error.path().expect("file errors carry a path");
    assert_eq!(
        path.file_name().and_then(|n| n.to_str()),
        Some(at_fault),
        "error {error} blames the wrong file"
    );
    assert!(
        error.to_string().contains(at_fault),
        "message `{error}` does not name {at_fault}"
    );
    error
}

#[test]
fn every_preset_round_trips_through_png() {
    let dir = temp_dir("round_trip");
    for preset in Preset::ALL {
        let volume = preset.volume();
        let descriptor = dir.join(format!("{}.tone", preset.name()));
        let written = volume.save(&descriptor).expect("save");
        assert_eq!(
            written,
            vec![descriptor.clone(), descriptor.with_extension("png")]
        );
        let loaded = ToneVolume::load(&descriptor).expect("load saved preset");
        assert_eq!(
            loaded,
            volume,
            "{} changed in the round trip",
            preset.name()
        );

        let list = dir.join(format!("{}_slices.tone", preset.name()));
        let written = volume.save_slices(&list).expect("save slices");
        assert_eq!(written.len(), volume.depth() as usize + 1);
        let loaded = ToneVolume::load(&list).expect("load slice list");
        assert_eq!(loaded, volume, "{} changed as a slice list", preset.name());
    }
}

#[test]
fn shipped_assets_are_the_presets_and_all_load() {
    let assets = repo().join("assets/volumes");
    for preset in Preset::ALL {
        let path = assets.join(format!("{}.tone", preset.name()));
        let loaded =
            ToneVolume::load(&path).unwrap_or_else(|e| panic!("{} must load: {e}", path.display()));
        assert_eq!(
            loaded,
            preset.volume(),
            "{} is stale: regenerate with `xtoon presets assets/volumes`",
            path.display()
        );
    }
    let mut descriptors = 0;
    for entry in std::fs::read_dir(&assets).expect("assets/volumes exists") {
        let path = entry.expect("dir entry").path();
        if path.extension().is_some_and(|e| e == "tone") {
            ToneVolume::load(&path).unwrap_or_else(|e| panic!("{e}"));
            descriptors += 1;
        }
    }
    assert!(descriptors >= Preset::ALL.len());
}

#[test]
fn every_preset_has_a_documented_contact_sheet() {
    let markdown =
        std::fs::read_to_string(repo().join("docs/volumes.md")).expect("docs/volumes.md exists");
    for preset in Preset::ALL {
        let relative = format!("volumes/{}.png", preset.name());
        assert!(
            repo().join("docs").join(&relative).is_file(),
            "docs/{relative} is missing: run `xtoon presets --sheets docs/volumes`"
        );
        assert!(
            markdown.contains(&relative),
            "docs/volumes.md does not show {relative}"
        );
    }
}

#[test]
fn sheets_load_in_both_layouts() {
    let dir = temp_dir("layouts");
    let volume = Preset::CrossHatching.volume();
    for (layout, word) in [
        (SliceLayout::Columns, "columns"),
        (SliceLayout::Rows, "rows"),
    ] {
        let png = dir.join(format!("hatch_{word}.png"));
        volume.write_sheet(&png, layout).expect("write sheet");
        let direct = load_sheet(&png, volume.depth(), layout).expect("load sheet");
        // Plain loading uses the default sampling; the texels are the same.
        assert_eq!(direct.texels(), volume.texels());
        assert_eq!(direct.filter(), VolumeFilter::Linear);
        assert_eq!(direct.address(), [VolumeAddress::Clamp; 3]);

        let descriptor = dir.join(format!("hatch_{word}.tone"));
        write_text(
            &descriptor,
            &format!(
                "# comment line\nimage = hatch_{word}.png   # trailing comment\n\
                 slices = {}\nlayout = {word}\naddress = repeat repeat clamp\n",
                volume.depth()
            ),
        );
        assert_eq!(ToneVolume::load(&descriptor).expect("load"), volume);
    }
}

#[test]
fn slice_folder_loads_in_file_name_order() {
    let dir = temp_dir("folder");
    let slices = dir.join("slices");
    std::fs::create_dir_all(&slices).expect("mkdir");
    for (name, code) in [("z02.png", 200u8), ("z00.png", 0), ("z01.png", 100)] {
        RgbaImage::from_pixel(3, 2, Rgba([code, code, code, 255]))
            .save(slices.join(name))
            .expect("write slice");
    }
    write_text(&slices.join("notes.txt"), "not a slice");
    let volume = load_slice_dir(&slices).expect("load folder");
    assert_eq!((volume.width(), volume.height(), volume.depth()), (3, 2, 3));
    for (z, code) in [(0, 0u8), (1, 100), (2, 200)] {
        assert_eq!(volume.texel(2, 1, z), Some([code, code, code, 255]));
    }
    let listed =
        load_slice_files(&[slices.join("z01.png"), slices.join("z00.png")]).expect("load list");
    assert_eq!(listed.texel(0, 0, 0), Some([100, 100, 100, 255]));
}

#[test]
fn slices_of_different_sizes() {
    let dir = temp_dir("sizes");
    write_png(&dir.join("a.png"), 4, 4);
    write_png(&dir.join("b.png"), 4, 5);
    let descriptor = dir.join("v.tone");
    write_text(&descriptor, "slice = a.png\nslice = b.png\n");
    let error = expect_error(&descriptor, "b.png");
    assert!(
        matches!(error.fault(), VolumeFault::SliceSizeMismatch { first, expected: (4, 4), found: (4, 5) }
            if first.ends_with("a.png")),
        "{error}"
    );
    assert!(error.to_string().contains("a.png"));
    // The same through the folder loader.
    let error = load_slice_dir(&dir).expect_err("mismatch");
    assert!(matches!(
        error.fault(),
        VolumeFault::SliceSizeMismatch { .. }
    ));
}

#[test]
fn slice_count_that_does_not_divide_the_image() {
    let dir = temp_dir("divide");
    write_png(&dir.join("sheet.png"), 10, 4);
    let descriptor = dir.join("v.tone");
    write_text(&descriptor, "image = sheet.png\nslices = 3\n");
    let error = expect_error(&descriptor, "sheet.png");
    assert!(matches!(
        error.fault(),
        VolumeFault::SlicesDoNotDivide {
            slices: 3,
            axis: "width",
            length: 10
        }
    ));
    write_text(
        &descriptor,
        "image = sheet.png\nslices = 3\nlayout = rows\n",
    );
    let error = expect_error(&descriptor, "sheet.png");
    assert!(matches!(
        error.fault(),
        VolumeFault::SlicesDoNotDivide {
            slices: 3,
            axis: "height",
            length: 4
        }
    ));
    assert!(error.to_string().contains("do not divide"));
}

#[test]
fn zero_size() {
    let dir = temp_dir("zero");
    write_png(&dir.join("sheet.png"), 4, 4);
    let descriptor = dir.join("v.tone");
    write_text(&descriptor, "image = sheet.png\nslices = 0\n");
    let error = expect_error(&descriptor, "sheet.png");
    assert!(matches!(
        error.fault(),
        VolumeFault::ZeroSize { depth: 0, .. }
    ));
    assert!(error.to_string().contains("zero size"));

    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).expect("mkdir");
    let error = load_slice_dir(&empty).expect_err("empty folder");
    assert_eq!(error.path(), Some(empty.as_path()));
    assert!(matches!(error.fault(), VolumeFault::ZeroSize { .. }));
}

#[test]
fn larger_than_the_device_limit() {
    let dir = temp_dir("large");
    let over = MAX_VOLUME_DIMENSION + 1;
    // One slice too wide.
    write_png(&dir.join("wide.png"), over, 1);
    let descriptor = dir.join("wide.tone");
    write_text(&descriptor, "image = wide.png\nslices = 1\n");
    let error = expect_error(&descriptor, "wide.png");
    assert!(matches!(
        error.fault(),
        VolumeFault::TooLarge { width, depth: 1, limit: 2048, .. } if *width == over
    ));
    // Too many slices of one texel.
    let descriptor = dir.join("deep.tone");
    write_text(&descriptor, &format!("image = wide.png\nslices = {over}\n"));
    let error = expect_error(&descriptor, "wide.png");
    assert!(matches!(
        error.fault(),
        VolumeFault::TooLarge { width: 1, depth, .. } if *depth == over
    ));
    assert!(error.to_string().contains("2048"));
    // Exactly at the limit is fine.
    write_png(&dir.join("limit.png"), MAX_VOLUME_DIMENSION, 1);
    let volume = load_sheet(&dir.join("limit.png"), 1, SliceLayout::Columns).expect("at limit");
    assert_eq!(volume.width(), MAX_VOLUME_DIMENSION);
}

#[test]
fn not_an_image() {
    let dir = temp_dir("garbage");
    write_text(&dir.join("noise.png"), "this is not a PNG");
    let descriptor = dir.join("v.tone");
    write_text(&descriptor, "image = noise.png\nslices = 1\n");
    let error = expect_error(&descriptor, "noise.png");
    assert!(matches!(error.fault(), VolumeFault::NotAnImage { .. }));
    assert!(error.to_string().contains("not a PNG image"));

    // A real PNG cut short: the header parses, the pixels do not.
    let good = dir.join("good.png");
    write_png(&good, 16, 16);
    let bytes = std::fs::read(&good).expect("read");
    std::fs::write(dir.join("cut.png"), &bytes[..bytes.len() / 2]).expect("write");
    write_text(&descriptor, "slice = good.png\nslice = cut.png\n");
    let error = expect_error(&descriptor, "cut.png");
    assert!(
        matches!(error.fault(), VolumeFault::NotAnImage { .. }),
        "{error}"
    );
}

#[test]
fn missing_files_name_the_file() {
    let dir = temp_dir("missing");
    let error = expect_error(&dir.join("absent.tone"), "absent.tone");
    assert!(matches!(error.fault(), VolumeFault::Io(_)));
    let descriptor = dir.join("v.tone");
    write_text(&descriptor, "image = nowhere.png\nslices = 2\n");
    let error = expect_error(&descriptor, "nowhere.png");
    assert!(matches!(error.fault(), VolumeFault::Io(_)));
}

#[test]
fn malformed_descriptors_name_the_line() {
    let cases: [(&str, usize, &str); 10] = [
        (
            "image = a.png\nslices = 2\nfliter = linear\n",
            3,
            "unknown key `fliter`",
        ),
        ("image = a.png\n", 0, "needs `slices"),
        ("image = a.png\nslices = two\n", 2, "whole number"),
        ("image = a.png\nslices = 2\nfilter = cubic\n", 3, "`cubic`"),
        (
            "image = a.png\nslices = 2\naddress = repeat clamp\n",
            3,
            "2 words",
        ),
        (
            "image = a.png\nslices = 2\naddress = mirror\n",
            3,
            "`mirror`",
        ),
        ("image = a.png\nslice = b.png\n", 0, "not both"),
        ("slices = 2\nslices = 2\n", 2, "given twice"),
        ("slice = a.png\nslices = 3\n", 2, "the 1 `slice` line"),
        ("just some words\n", 1, "key = value"),
    ];
    let dir = temp_dir("descriptor");
    for (index, (text, line, message)) in cases.into_iter().enumerate() {
        let descriptor = dir.join(format!("case{index}.tone"));
        write_text(&descriptor, text);
        let error = expect_error(&descriptor, &format!("case{index}.tone"));
        match error.fault() {
            VolumeFault::Descriptor {
                line: found,
                message: found_message,
            } => {
                assert_eq!(*found, line, "case {index}: {error}");
                assert!(found_message.contains(message), "case {index}: {error}");
            }
            other => panic!("case {index}: expected a descriptor error, got {other}"),
        }
    }
    // Not UTF-8.
    let descriptor = dir.join("binary.tone");
    std::fs::write(&descriptor, [0xff, 0xfe, 0x00]).expect("write");
    let error = expect_error(&descriptor, "binary.tone");
    assert!(error.to_string().contains("UTF-8"));
}

#[test]
fn descriptor_text_round_trips() {
    let descriptor = Descriptor {
        source: SliceSource::Sheet {
            image: "x.png".to_owned(),
            slices: 7,
            layout: SliceLayout::Rows,
        },
        filter: VolumeFilter::Nearest,
        address: [
            VolumeAddress::Clamp,
            VolumeAddress::Repeat,
            VolumeAddress::Clamp,
        ],
    };
    assert_eq!(
        Descriptor::parse(&descriptor.to_text()).expect("parse"),
        descriptor
    );
    let list = Descriptor {
        source: SliceSource::List(vec!["a.png".to_owned(), "b.png".to_owned()]),
        filter: VolumeFilter::Linear,
        address: [VolumeAddress::Repeat; 3],
    };
    assert_eq!(Descriptor::parse(&list.to_text()).expect("parse"), list);
    assert_eq!(
        Descriptor::parse("slice = a.png\naddress = repeat\n")
            .expect("parse")
            .address,
        [VolumeAddress::Repeat; 3]
    );
}

#[test]
fn grey_and_16_bit_pngs_are_accepted() {
    let dir = temp_dir("formats");
    let grey = image::GrayImage::from_fn(2, 1, |x, _| image::Luma([if x == 0 { 10 } else { 200 }]));
    grey.save(dir.join("grey.png")).expect("write grey");
    let volume = load_sheet(&dir.join("grey.png"), 2, SliceLayout::Columns).expect("grey PNG");
    assert_eq!(volume.texel(0, 0, 1), Some([200, 200, 200, 255]));

    let deep = image::ImageBuffer::<image::Rgba<u16>, Vec<u16>>::from_pixel(
        1,
        1,
        image::Rgba([65535, 0, 32896, 65535]),
    );
    deep.save(dir.join("deep.png")).expect("write 16-bit");
    let volume = load_sheet(&dir.join("deep.png"), 1, SliceLayout::Columns).expect("16-bit PNG");
    assert_eq!(volume.texel(0, 0, 0), Some([255, 0, 128, 255]));
}
