fn main() {
    let path = std::env::args().nth(1).unwrap();
    let reps: usize = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(3);
    let loaded = xtoon_geometry::io::load_mesh(std::path::Path::new(&path)).unwrap();
    let mut first = None;
    for _ in 0..reps {
        let t = std::time::Instant::now();
        let s = xtoon_geometry::SurfaceMesh::new(&loaded.positions, &loaded.indices).unwrap();
        let w = t.elapsed();
        let t = std::time::Instant::now();
        let c = if std::env::var_os("INTO").is_some() {
            s.into_curvature_values(xtoon_geometry::CurvatureMethod::Smoothed)
        } else {
            s.curvature_values(xtoon_geometry::CurvatureMethod::Smoothed)
        };
        let e = t.elapsed();
        println!(
            "weld {:.4} curvature {:.4}",
            w.as_secs_f64(),
            e.as_secs_f64()
        );
        let sum: f64 = c.mean.iter().map(|&x| x as f64).sum();
        if first.is_none() {
            first = Some(sum);
            eprintln!(
                "checksum {:e} {:08x}",
                sum,
                c.mean
                    .iter()
                    .fold(0u32, |h, x| h.rotate_left(5) ^ x.to_bits())
            );
        }
    }
}
