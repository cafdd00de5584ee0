use glam::{DVec3, Vec3};
use pemlight_core::cube::{luminance, Face};
use pemlight_core::env::{load_environment, EnvOptions};
use pemlight_core::median_cut::{median_cut, SplitMode};
use pemlight_core::regions::{polygon, rect_corners, region_lights, region_terms};
use pemlight_core::scene::EnvSource;
use std::path::PathBuf;

fn main() {
    let path = std::env::args().nth(1).unwrap();
    let n_regions: usize = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(64);
    let opts = EnvOptions {
        face_size: 128,
        ..Default::default()
    };
    let (cube, _) = load_environment(&EnvSource::File(PathBuf::from(&path)), &opts).unwrap();
    let size = cube.size;
    // exact texel vector solid angles
    let mut texels = Vec::new();
    for f in 0..6 {
        let face = Face::from_index(f).unwrap();
        for y in 0..size {
            for x in 0..size {
                let c = rect_corners(face, [x, y, x + 1, y + 1], size);
                let phi = polygon::vector_solid_angle(&c);
                let l = luminance(cube.get(face, x, y)) as f64;
                texels.push((phi, l, c));
            }
        }
    }
    let lights = median_cut(&cube, n_regions, SplitMode::Global).unwrap();
    let regions = region_lights(&cube, &lights);
    let mut rng = 12345u64;
    let mut rnd = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut er, mut el, mut n_s) = (Vec::new(), Vec::new(), 0usize);
    let mut esub = vec![Vec::new(), Vec::new(), Vec::new()];
    for _ in 0..400 {
        let z = 2.0 * rnd() - 1.0;
        let a = std::f64::consts::TAU * rnd();
        let s = (1.0 - z * z).sqrt();
        let n = DVec3::new(s * a.cos(), z, s * a.sin());
        let nf = n.as_vec3();
        // brute force: per texel, exact clipped integral for straddling texels
        let mut exact = 0.0;
        for (phi, l, c) in &texels {
            let d = n.dot(*phi);
            let above = c.iter().all(|v| n.dot(*v) >= 0.0);
            let below = c.iter().all(|v| n.dot(*v) <= 0.0);
            if above {
                exact += l * d;
            } else if !below {
                let q = c.map(|v| v.as_vec3());
                exact += l * polygon::clipped_cosine(&q, nf) as f64;
            }
        }
        exact /= std::f64::consts::PI;
        let mut reg = 0.0;
        let mut lig = 0.0;
        for (k, li) in lights.lights.iter().enumerate() {
            if li.faces.len() != 1 {
                continue;
            }
            let _ = k;
        }
        for (si, &sub) in [2usize, 4, 8].iter().enumerate() {
            let mut tot = 0.0;
            for (r, li) in regions.iter().zip(&lights.lights) {
                let t = region_terms(r, nf);
                if !(t.above > 0.0 && t.above < 1.0) || li.faces.len() != 1 {
                    tot += luminance(t.diffuse) as f64;
                    continue;
                }
                let [x0, y0, x1, y1] = li.rect;
                let fi = li.face.index();
                let (sx, sy) = (sub.min(x1 - x0), sub.min(y1 - y0));
                for j in 0..sy {
                    for i in 0..sx {
                        let ax = x0 + (x1 - x0) * i / sx;
                        let bx = x0 + (x1 - x0) * (i + 1) / sx;
                        let ay = y0 + (y1 - y0) * j / sy;
                        let by = y0 + (y1 - y0) * (j + 1) / sy;
                        let mut d = DVec3::ZERO;
                        let mut p = 0.0;
                        let mut om = 0.0;
                        for y in ay..by {
                            for x in ax..bx {
                                let (phi, l, _) = &texels[fi * size * size + y * size + x];
                                d += *phi * *l;
                                p += l * pemlight_core::cube::texel_solid_angle(x, y, size);
                                om += pemlight_core::cube::texel_solid_angle(x, y, size);
                            }
                        }
                        let c = rect_corners(li.face, [ax, ay, bx, by], size);
                        let above = c.iter().all(|v| n.dot(*v) >= 0.0);
                        let below = c.iter().all(|v| n.dot(*v) <= 0.0);
                        if above {
                            tot += n.dot(d) / std::f64::consts::PI;
                        } else if !below {
                            let q = c.map(|v| v.as_vec3());
                            let down = polygon::clipped_cosine(&q, -nf) as f64;
                            tot += (n.dot(d) + p / om * down).max(0.0) / std::f64::consts::PI;
                        }
                    }
                }
            }
            esub[si].push((tot - exact) / exact.max(1e-9));
        }
        for (r, li) in regions.iter().zip(&lights.lights) {
            let t = region_terms(r, nf);
            reg += luminance(t.diffuse) as f64;
            let p = 0.2126 * li.power[0] + 0.7152 * li.power[1] + 0.0722 * li.power[2];
            lig += p * (li.direction.as_dvec3().dot(n)).max(0.0) / std::f64::consts::PI;
            if t.above > 0.0 && t.above < 1.0 {
                n_s += 1;
            }
        }
        er.push((reg - exact) / exact.max(1e-9));
        el.push((lig - exact) / exact.max(1e-9));
    }
    let stat = |v: &mut Vec<f64>| {
        v.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let m: f64 = v.iter().map(|x| x.abs()).sum::<f64>() / v.len() as f64;
        (
            m,
            v[v.len() / 10],
            v[v.len() / 2],
            v[9 * v.len() / 10],
            v[0],
            v[v.len() - 1],
        )
    };
    println!(
        "{path} N={n_regions}: straddlers/normal {:.1}",
        n_s as f64 / 400.0
    );
    println!(
        "  regions rel err: mean|.| p10 p50 p90 min max {:?}",
        stat(&mut er)
    );
    println!(
        "  lights  rel err: mean|.| p10 p50 p90 min max {:?}",
        stat(&mut el)
    );
    for (k, v) in esub.iter_mut().enumerate() {
        println!("  sub {} rel err: {:?}", [2, 4, 8][k], stat(v));
    }
    let _ = Vec3::ZERO;
}
