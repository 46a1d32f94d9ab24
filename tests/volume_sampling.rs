//! CPU sampling, builders and Bevy image conversion of tone volumes.

use bevy::image::{ImageAddressMode, ImageFilterMode, ImageSampler};
use bevy::math::{Vec3, Vec4};
use bevy::render::render_resource::{TextureDimension, TextureFormat};
use bevy_xtoon::volume::{
    MAX_VOLUME_DIMENSION, ToneVolume, VolumeAddress, VolumeError, VolumeFault, VolumeFilter,
    decode_texel, linear_to_srgb, srgb_to_linear,
};
use image::{Rgba, RgbaImage};

const EPS: f32 = 1e-6;

fn grey(code: u8) -> [u8; 4] {
    [code, code, code, 255]
}

/// 4×1×1 volume with distinct greys, so the sampled texel can be identified.
fn row(filter: VolumeFilter, address: VolumeAddress) -> ToneVolume {
    ToneVolume::new(4, 1, 1, vec![grey(0), grey(60), grey(120), grey(255)])
        .expect("valid volume")
        .with_filter(filter)
        .with_address([address, VolumeAddress::Clamp, VolumeAddress::Clamp])
}

fn assert_close(a: Vec4, b: Vec4, tolerance: f32) {
    assert!(
        (a - b).abs().max_element() <= tolerance,
        "{a} differs from {b} by more than {tolerance}"
    );
}

fn at_x(volume: &ToneVolume, x: f32) -> Vec4 {
    volume.sample(Vec3::new(x, 0.5, 0.5))
}

#[test]
fn nearest_picks_floor_of_c_times_n_with_clamp() {
    let volume = row(VolumeFilter::Nearest, VolumeAddress::Clamp);
    let texel = |i: u32| decode_texel(volume.texel(i, 0, 0).expect("in range"));
    let cases = [
        (-0.3, 0),
        (0.0, 0),
        (0.2499, 0),
        (0.2501, 1),
        (0.5, 2),
        (0.99, 3),
        (1.0, 3),
        (1.7, 3),
    ];
    for (c, expected) in cases {
        assert_close(at_x(&volume, c), texel(expected), EPS);
    }
}

#[test]
fn nearest_wraps_with_repeat() {
    let volume = row(VolumeFilter::Nearest, VolumeAddress::Repeat);
    let texel = |i: u32| decode_texel(volume.texel(i, 0, 0).expect("in range"));
    let cases = [(-0.1, 3), (-0.26, 2), (1.0, 0), (1.3, 1), (2.8, 3)];
    for (c, expected) in cases {
        assert_close(at_x(&volume, c), texel(expected), EPS);
    }
}

#[test]
fn linear_is_exact_at_texel_centers() {
    for address in [VolumeAddress::Clamp, VolumeAddress::Repeat] {
        let volume = row(VolumeFilter::Linear, address);
        for i in 0..4 {
            let center = (i as f32 + 0.5) / 4.0;
            let expected = decode_texel(volume.texel(i, 0, 0).expect("in range"));
            assert_close(at_x(&volume, center), expected, 1e-5);
        }
    }
}

#[test]
fn linear_interpolates_in_linear_space_not_srgb() {
    let volume = ToneVolume::new(2, 1, 1, vec![grey(0), grey(255)])
        .expect("valid")
        .with_filter(VolumeFilter::Linear);
    // Halfway between the two centres: the GPU averages decoded values.
    let middle = at_x(&volume, 0.5);
    assert_close(middle, Vec4::new(0.5, 0.5, 0.5, 1.0), 1e-5);
    // An sRGB-space average would read as code 128, i.e. about 0.216 linear.
    assert!((middle.x - srgb_to_linear(128)).abs() > 0.2);
    // A quarter of the way: weight 0.25 on the lit texel (texel space 0.5 - 0.5 + 0.25).
    assert_close(at_x(&volume, 0.375), Vec4::new(0.25, 0.25, 0.25, 1.0), 1e-5);
}

#[test]
fn linear_edges_clamp_or_wrap() {
    let clamp = row(VolumeFilter::Linear, VolumeAddress::Clamp);
    let first = decode_texel(grey(0));
    let last = decode_texel(grey(255));
    // Clamp: below the first centre only the first texel contributes.
    assert_close(at_x(&clamp, 0.0), first, EPS);
    assert_close(at_x(&clamp, -5.0), first, EPS);
    assert_close(at_x(&clamp, 1.0), last, EPS);
    // Repeat: the edge blends the first and last texels equally.
    let repeat = row(VolumeFilter::Linear, VolumeAddress::Repeat);
    assert_close(at_x(&repeat, 0.0), (first + last) * 0.5, 1e-5);
    assert_close(at_x(&repeat, 1.0), (first + last) * 0.5, 1e-5);
    // One period later is the same sample.
    assert_close(at_x(&repeat, 0.3), at_x(&repeat, 1.3), 1e-5);
}

#[test]
fn trilinear_center_is_mean_of_eight_texels() {
    let codes = [0u8, 30, 70, 110, 150, 190, 230, 255];
    let volume = ToneVolume::new(2, 2, 2, codes.iter().map(|&c| grey(c)).collect()).expect("valid");
    let mean = codes
        .iter()
        .map(|&c| decode_texel(grey(c)))
        .fold(Vec4::ZERO, |a, b| a + b)
        / 8.0;
    assert_close(volume.sample(Vec3::splat(0.5)), mean, 1e-5);
    // At a corner texel centre only that texel counts.
    assert_close(
        volume.sample(Vec3::new(0.75, 0.25, 0.75)),
        decode_texel(grey(codes[1 + 2 * 2])),
        1e-5,
    );
}

#[test]
fn addressing_is_per_axis() {
    // x repeats, z clamps: same volume, coordinate past 1 on each axis.
    let x_repeats = [
        VolumeAddress::Repeat,
        VolumeAddress::Clamp,
        VolumeAddress::Clamp,
    ];
    let texels = vec![grey(0), grey(100), grey(200), grey(255)];
    let volume = ToneVolume::new(2, 1, 2, texels)
        .expect("valid")
        .with_filter(VolumeFilter::Nearest)
        .with_address(x_repeats);
    let sample = |x: f32, z: f32| volume.sample(Vec3::new(x, 0.5, z));
    assert_close(sample(1.25, 0.25), decode_texel(grey(0)), EPS);
    assert_close(sample(0.25, 1.75), decode_texel(grey(200)), EPS);
    assert_close(sample(1.75, 1.75), decode_texel(grey(255)), EPS);
}

#[test]
fn alpha_is_linear() {
    let volume = ToneVolume::new(1, 1, 1, vec![[255, 255, 255, 128]]).expect("valid");
    assert!((volume.sample(Vec3::splat(0.5)).w - 128.0 / 255.0).abs() < EPS);
}

#[test]
fn non_finite_coordinates_do_not_panic() {
    for filter in [VolumeFilter::Linear, VolumeFilter::Nearest] {
        for address in [VolumeAddress::Clamp, VolumeAddress::Repeat] {
            let volume = row(filter, address);
            for c in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 1e30, -1e30] {
                let s = volume.sample(Vec3::new(c, c, c));
                assert!(s.is_finite(), "{filter:?} {address:?} at {c}: {s}");
            }
        }
    }
}

#[test]
fn srgb_transfer_round_trips_every_code() {
    for code in 0..=255u8 {
        assert_eq!(linear_to_srgb(srgb_to_linear(code)), code);
    }
    assert!((srgb_to_linear(255) - 1.0).abs() < EPS);
    assert_eq!(srgb_to_linear(0), 0.0);
    // A known mid value: sRGB 0.5 is about 0.214 linear.
    assert!((srgb_to_linear(128) - 0.2158605).abs() < 1e-4);
}

#[test]
fn from_fn_evaluates_texel_centers() {
    let volume = ToneVolume::from_fn(4, 2, 3, |p| Vec4::new(p.x, p.y, p.z, 1.0)).expect("valid");
    for z in 0..3 {
        for y in 0..2 {
            for x in 0..4 {
                let center = Vec3::new(
                    (x as f32 + 0.5) / 4.0,
                    (y as f32 + 0.5) / 2.0,
                    (z as f32 + 0.5) / 3.0,
                );
                let sampled = volume.sample(center);
                // One sRGB code step is at most 0.013 in linear terms near white.
                assert_close(sampled, center.extend(1.0), 0.007);
            }
        }
    }
}

#[test]
fn ramp_builder_makes_a_one_row_volume() {
    let ramp = [grey(10), grey(90), grey(250)];
    let volume = ToneVolume::from_ramp(&ramp).expect("valid");
    assert_eq!((volume.width(), volume.height(), volume.depth()), (3, 1, 1));
    assert_eq!(volume.texels(), &ramp);
    // y and z do not matter under clamp.
    assert_close(
        volume.sample(Vec3::new(0.5, 0.0, 0.0)),
        volume.sample(Vec3::new(0.5, 1.0, 1.0)),
        EPS,
    );
    assert!(matches!(
        ToneVolume::from_ramp(&[]).map_err(|e| e.fault().to_string()),
        Err(m) if m.contains("zero size")
    ));
}

fn two_by_two(codes: [u8; 4]) -> RgbaImage {
    RgbaImage::from_fn(2, 2, |x, y| Rgba(grey(codes[(x + 2 * y) as usize])))
}

#[test]
fn xtoon_builder_replicates_along_z() {
    let texture = two_by_two([0, 80, 160, 240]);
    let volume = ToneVolume::from_xtoon(&texture, 5).expect("valid");
    assert_eq!(volume.depth(), 5);
    for z in 0..5 {
        assert_eq!(volume.slice(z).as_ref(), Some(&texture));
    }
    assert!(volume.slice(5).is_none());
}

#[test]
fn xtoon_pair_builder_interpolates_along_z_in_linear_space() {
    let near = two_by_two([0, 0, 255, 255]);
    let far = two_by_two([255, 0, 255, 0]);
    let volume = ToneVolume::from_xtoon_pair(&near, &far, 3).expect("valid");
    assert_eq!(volume.slice(0).as_ref(), Some(&near));
    assert_eq!(volume.slice(2).as_ref(), Some(&far));
    let middle = volume.texel(0, 0, 1).expect("in range");
    assert_eq!(middle[0], linear_to_srgb(0.5));
    assert_eq!(volume.texel(1, 0, 1), Some(grey(0)));
    assert_eq!(volume.texel(0, 1, 1), Some(grey(255)));

    let other = RgbaImage::new(3, 2);
    assert!(matches!(
        ToneVolume::from_xtoon_pair(&near, &other, 3).map_err(|e| e.fault().to_string()),
        Err(m) if m.contains("3x2")
    ));
    assert!(ToneVolume::from_xtoon_pair(&near, &far, 1).is_err());
}

#[test]
fn slices_builder_checks_sizes() {
    let a = two_by_two([1, 2, 3, 4]);
    let b = two_by_two([5, 6, 7, 8]);
    let volume = ToneVolume::from_slices(&[a.clone(), b.clone()]).expect("valid");
    assert_eq!(volume.slice(1).as_ref(), Some(&b));
    assert_eq!(volume.texel(1, 1, 0), Some(grey(4)));

    let error = ToneVolume::from_slices(&[a, RgbaImage::new(2, 3)]).expect_err("mismatch");
    assert!(matches!(
        error.fault(),
        VolumeFault::SliceSizeMismatch {
            expected: (2, 2),
            found: (2, 3),
            ..
        }
    ));
    assert!(error.path().is_none());
}

#[test]
fn builders_reject_zero_oversized_and_short_data() {
    let zero = ToneVolume::new(0, 1, 1, vec![]).expect_err("zero");
    assert!(matches!(
        zero.fault(),
        VolumeFault::ZeroSize { width: 0, .. }
    ));

    let over = MAX_VOLUME_DIMENSION + 1;
    let big = ToneVolume::from_ramp(&vec![grey(0); over as usize]).expect_err("too large");
    assert!(matches!(
        big.fault(),
        VolumeFault::TooLarge { width, limit: 2048, .. } if *width == over
    ));
    // The limit itself is allowed.
    assert!(ToneVolume::from_ramp(&vec![grey(0); MAX_VOLUME_DIMENSION as usize]).is_ok());

    let short = ToneVolume::new(2, 2, 2, vec![grey(0); 7]).expect_err("short");
    assert!(matches!(
        short,
        VolumeError::Build(VolumeFault::DataLength {
            expected: 8,
            found: 7,
            ..
        })
    ));
    assert!(short.to_string().contains("7 texels"));
}

#[test]
fn image_is_3d_srgb_with_matching_sampler() {
    let volume = ToneVolume::from_fn(3, 2, 4, |p| p.extend(0.5))
        .expect("valid")
        .with_filter(VolumeFilter::Nearest)
        .with_address([
            VolumeAddress::Repeat,
            VolumeAddress::Repeat,
            VolumeAddress::Clamp,
        ]);
    let image = volume.to_image();
    let descriptor = &image.texture_descriptor;
    assert_eq!(descriptor.dimension, TextureDimension::D3);
    assert_eq!(descriptor.format, TextureFormat::Rgba8UnormSrgb);
    assert_eq!(
        (
            descriptor.size.width,
            descriptor.size.height,
            descriptor.size.depth_or_array_layers
        ),
        (3, 2, 4)
    );
    assert_eq!(descriptor.mip_level_count, 1);
    let data = image.data.as_ref().expect("CPU data");
    assert_eq!(data.len(), 3 * 2 * 4 * 4);
    assert_eq!(
        &data[4 * 7..4 * 8],
        &volume.texel(1, 0, 1).expect("in range")
    );
    let ImageSampler::Descriptor(sampler) = &image.sampler else {
        panic!("a volume image carries its own sampler");
    };
    assert_eq!(sampler.address_mode_u, ImageAddressMode::Repeat);
    assert_eq!(sampler.address_mode_v, ImageAddressMode::Repeat);
    assert_eq!(sampler.address_mode_w, ImageAddressMode::ClampToEdge);
    assert_eq!(sampler.mag_filter, ImageFilterMode::Nearest);
    assert_eq!(sampler.min_filter, ImageFilterMode::Nearest);

    assert_eq!(ToneVolume::from_image(&image).expect("a volume"), volume);
}

#[test]
fn from_image_rejects_non_volumes() {
    let flat = bevy::image::Image::default();
    let error = ToneVolume::from_image(&flat).expect_err("2D image");
    assert!(matches!(error.fault(), VolumeFault::NotAVolume { .. }));
    assert!(error.to_string().contains("D2"));
}
