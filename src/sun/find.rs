//! Bright regions and the rule that picks the sun.
//!
//! A pixel is bright when its luminance exceeds [`THRESHOLD_FACTOR`] times the environment's
//! mean (the bright set's default rule). Bright pixels form regions by 8-connectivity on the
//! lat-long grid, with the `u` seam joined and each pole's row joined all round (its pixels
//! meet at the pole). The sun is the region holding the most energy (`∫ lum dl`) when it is
//! compact (the uniform disc with its mean angular distance is at most [`MAX_RADIUS_DEG`]
//! in radius, or two pixel heights on a coarser input) and dominant (at least [`DOMINANCE`] times the energy of the next region); otherwise
//! there is no sun (an overcast sky has no bright region; a studio's lamps are several of
//! comparable energy). With a direction given, the region nearest to it is taken instead,
//! if one lies within [`NEAR_DEG`] of it.

use crate::bright::luminance;
use crate::equirect;
use crate::input::Environment;
use glam::DVec3;

/// A pixel is bright above this many times the mean luminance.
pub const THRESHOLD_FACTOR: f64 = 30.0;
/// The sun's equivalent disc is at most this radius, in degrees (or two pixel heights, on
/// an input too coarse to resolve 5 degrees).
pub const MAX_RADIUS_DEG: f64 = 5.0;
/// The sun holds at least this many times the energy of the next region.
pub const DOMINANCE: f64 = 3.0;
/// With `--sun-direction`, the chosen region's nearest pixel lies within this many degrees.
pub const NEAR_DEG: f64 = 5.0;

/// One connected bright region.
#[derive(Clone, Debug)]
pub struct Region {
    /// Pixel indices (`row * width + col`), ascending.
    pub pixels: Vec<usize>,
    /// `∫ lum dl` over its pixels.
    pub energy: f64,
    /// Its energy-weighted centre.
    pub centre: DVec3,
    /// Radius of the uniform disc with the same mean angular distance from the centre.
    pub radius: f64,
}

/// The sun's region, with the luminance threshold that made it and how it was chosen.
#[derive(Clone, Debug)]
pub struct Found {
    /// The region.
    pub region: Region,
    /// Luminance above which pixels were bright.
    pub threshold: f64,
    /// The environment's whole `∫ lum dl`.
    pub total_energy: f64,
    /// `∫ lum dl` of the next region (0 when none).
    pub next_energy: f64,
    /// The rule, in words.
    pub chosen_by: String,
}

/// A run of bright pixels `[start, end)` in a row.
struct Run {
    row: usize,
    start: usize,
    end: usize,
}

fn root(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

fn join(parent: &mut [usize], a: usize, b: usize) {
    let (ra, rb) = (root(parent, a), root(parent, b));
    if ra != rb {
        // The smaller root wins, so labels do not depend on the order of joins.
        parent[ra.max(rb)] = ra.min(rb);
    }
}

/// Every region of pixels with luminance above `threshold`, most energy first.
pub fn regions(env: &Environment, threshold: f64) -> Vec<Region> {
    let (w, h) = (env.width, env.height);
    let mut runs: Vec<Run> = Vec::new();
    let mut row_start = vec![0usize; h + 1];
    for row in 0..h {
        row_start[row] = runs.len();
        let px = &env.pixels[row * w..(row + 1) * w];
        let mut c = 0;
        while c < w {
            if luminance(px[c]) > threshold {
                let start = c;
                while c < w && luminance(px[c]) > threshold {
                    c += 1;
                }
                runs.push(Run { row, start, end: c });
            } else {
                c += 1;
            }
        }
    }
    row_start[h] = runs.len();
    let mut parent: Vec<usize> = (0..runs.len()).collect();
    for row in 0..h {
        let this = row_start[row]..row_start[row + 1];
        // The seam: a run ending at the last column touches one starting at column 0.
        if this.len() > 1 && runs[this.start].start == 0 && runs[this.end - 1].end == w {
            join(&mut parent, this.start, this.end - 1);
        }
        // A pole's row: all its pixels meet at the pole.
        if row == 0 || row == h - 1 {
            for i in this.clone().skip(1) {
                join(&mut parent, this.start, i);
            }
        }
        if row + 1 < h {
            let next = row_start[row + 1]..row_start[row + 2];
            if next.is_empty() {
                continue;
            }
            for i in this.clone() {
                let a = &runs[i];
                // Runs of the next row touching [a.start - 1, a.end] (8-connected); they are
                // sorted by column, so the first is found by bisection.
                let first = next.start + runs[next.clone()].partition_point(|b| b.end < a.start);
                for j in first..next.end {
                    if runs[j].start > a.end {
                        break;
                    }
                    join(&mut parent, i, j);
                }
                // Diagonal neighbours across the u seam.
                if a.end == w && runs[next.start].start == 0 {
                    join(&mut parent, i, next.start);
                }
                if a.start == 0 && runs[next.end - 1].end == w {
                    join(&mut parent, i, next.end - 1);
                }
            }
        }
    }
    let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for i in 0..runs.len() {
        let r = root(&mut parent, i);
        let g = groups.entry(r).or_default();
        let run = &runs[i];
        g.extend((run.start..run.end).map(|c| run.row * w + c));
    }
    let mut out: Vec<Region> = groups
        .into_values()
        .map(|mut pixels| {
            pixels.sort_unstable();
            region(env, pixels)
        })
        .collect();
    // Most energy first; ties by first pixel, so the order never depends on the map.
    out.sort_by(|a, b| {
        b.energy
            .total_cmp(&a.energy)
            .then(a.pixels[0].cmp(&b.pixels[0]))
    });
    out
}

/// A region's energy, centre and equivalent radius from its pixels.
fn region(env: &Environment, pixels: Vec<usize>) -> Region {
    let (w, h) = (env.width, env.height);
    let weighted: Vec<(usize, f64)> = pixels
        .iter()
        .map(|&i| {
            (
                i,
                luminance(env.pixels[i]) * equirect::pixel_solid_angle(w, h, i / w),
            )
        })
        .collect();
    let (centre, energy) = weighted_centre(w, h, &weighted);
    let radius = equivalent_radius(w, h, &weighted, centre);
    Region {
        pixels,
        energy,
        centre,
        radius,
    }
}

/// The weighted mean direction of `pixels` (`(index, weight)`, normalised) and the weights'
/// sum.
pub fn weighted_centre(w: usize, h: usize, pixels: &[(usize, f64)]) -> (DVec3, f64) {
    let (mut sum, mut total) = (DVec3::ZERO, 0.0);
    for &(i, e) in pixels {
        sum += e * equirect::pixel_dir(w, h, i % w, i / w);
        total += e;
    }
    (sum.try_normalize().unwrap_or(DVec3::Y), total)
}

/// Radius of the uniform disc whose mean angular distance from `centre` equals the
/// weighted one of `pixels` (`(index, weight)`; a disc of radius `rho` has `2 rho / 3`; each pixel's
/// distance is taken with its own extent, `sqrt(psi^2 + o / 6)` for a square of solid angle
/// `o`). The mean distance is what sets a disc's irradiance where the horizon cuts it.
pub fn equivalent_radius(w: usize, h: usize, pixels: &[(usize, f64)], centre: DVec3) -> f64 {
    let (mut m1, mut total) = (0.0, 0.0);
    for &(i, e) in pixels {
        let d = equirect::pixel_dir(w, h, i % w, i / w);
        let psi = centre.dot(d).clamp(-1.0, 1.0).acos();
        let own = equirect::pixel_solid_angle(w, h, i / w) / 6.0;
        m1 += e * (psi * psi + own).sqrt();
        total += e;
    }
    if total > 0.0 {
        1.5 * m1 / total
    } else {
        0.0
    }
}

/// Smallest angle between `d` and a pixel centre of `region`.
fn nearest_angle(env: &Environment, region: &Region, d: DVec3) -> f64 {
    let (w, h) = (env.width, env.height);
    region
        .pixels
        .iter()
        .map(|&i| {
            d.dot(equirect::pixel_dir(w, h, i % w, i / w))
                .clamp(-1.0, 1.0)
                .acos()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Finds the sun of `env` (near `direction`, when given), or says in one line why there is
/// none.
pub fn find(env: &Environment, direction: Option<DVec3>) -> Result<Found, String> {
    let lum_mean = luminance(env.mean().map(|v| v as f32));
    let total_energy = 4.0 * std::f64::consts::PI * lum_mean;
    let threshold = THRESHOLD_FACTOR * lum_mean;
    let mut regions = regions(env, threshold);
    let pct = |e: f64| 100.0 * e / total_energy.max(f64::MIN_POSITIVE);
    if regions.is_empty() {
        return Err(format!(
            "no pixel is brighter than {THRESHOLD_FACTOR}x the mean luminance (an overcast sky?)"
        ));
    }
    let (index, chosen_by) = match direction {
        Some(d) => {
            let near = regions
                .iter()
                .enumerate()
                .map(|(k, r)| (k, nearest_angle(env, r, d)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .expect("regions is not empty");
            if near.1 > NEAR_DEG.to_radians() {
                return Err(format!(
                    "no region brighter than {THRESHOLD_FACTOR}x the mean luminance lies within {NEAR_DEG} degrees of --sun-direction (the nearest is {:.1} degrees away)",
                    near.1.to_degrees()
                ));
            }
            (
                near.0,
                format!(
                    "--sun-direction: the region of pixels above {THRESHOLD_FACTOR}x the mean luminance nearest to the given direction (within {NEAR_DEG} degrees); the direction is the given one"
                ),
            )
        }
        None => {
            let first = &regions[0];
            let limit = MAX_RADIUS_DEG.max(2.0 * 180.0 / env.height as f64);
            if first.radius.to_degrees() > limit {
                return Err(format!(
                    "the brightest region ({:.1} % of the energy) is not compact: its equivalent disc is {:.1} degrees in radius, more than {limit:.1}",
                    pct(first.energy),
                    first.radius.to_degrees()
                ));
            }
            if let Some(second) = regions.get(1) {
                if first.energy < DOMINANCE * second.energy {
                    return Err(format!(
                        "no single source dominates: the two brightest regions hold {:.1} % and {:.1} % of the energy, less than {DOMINANCE}x apart (several lamps?)",
                        pct(first.energy),
                        pct(second.energy)
                    ));
                }
            }
            (
                0,
                format!(
                    "the connected region of pixels above {THRESHOLD_FACTOR}x the mean luminance holding the most energy, compact (equivalent disc radius at most {limit:.1} degrees) and dominant (at least {DOMINANCE}x the next region's energy)"
                ),
            )
        }
    };
    let next_energy = regions
        .iter()
        .enumerate()
        .find(|(k, _)| *k != index)
        .map_or(0.0, |(_, r)| r.energy);
    Ok(Found {
        region: regions.swap_remove(index),
        threshold,
        total_energy,
        next_energy,
        chosen_by,
    })
}
