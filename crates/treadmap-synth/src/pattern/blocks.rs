//! All-terrain blocks: the tread is everything not in a groove; circumferential grooves make
//! rows, inclined lateral grooves cut each row into blocks, sipes are closed slots in blocks,
//! and the tread ends at the shoulders with a wide drafted drop.

use super::{PatternSample, SurfaceClass, WallProfile, WallZone, wrap};
use crate::error::SpecError;
use crate::spec::{BlockSpec, WallSpec};
use nalgebra::Vector2;
use std::f64::consts::TAU;

#[derive(Clone, Debug, PartialEq)]
struct Row {
    /// `v` range of the row: from groove centre to groove centre (±∞ at the ends).
    v_min: f64,
    v_max: f64,
    /// Block top extent across the row (groove edges, tread edge).
    top_min: f64,
    top_max: f64,
    tan_angle: f64,
    cos_angle: f64,
    half_width: f64,
    phase: f64,
    sipes: bool,
}

#[derive(Clone, Debug, PartialEq)]
pub struct BlockPattern {
    radius: f64,
    phase: f64,
    period: f64,
    pitch: f64,
    pitches: u32,
    tread_half_width: f64,
    /// (centre, half width) of the circumferential grooves.
    grooves: Vec<(f64, f64)>,
    rows: Vec<Row>,
    wall: WallProfile,
    shoulder: WallProfile,
    sipe: WallProfile,
    sipe_half_width: f64,
    sipe_end_margin: f64,
}

/// Which outline a distance was measured to.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Edge {
    Groove,
    Shoulder,
}

impl BlockPattern {
    pub fn new(spec: &BlockSpec) -> Result<BlockPattern, SpecError> {
        let bad = |m: &str| Err(SpecError::Tread(m.to_string()));
        if spec.pitches == 0 {
            return bad("block tread needs at least one pitch");
        }
        if spec.rows.len() != spec.circumferential_grooves.len() + 1 {
            return bad("block tread needs one row more than circumferential grooves");
        }
        let grooves: Vec<(f64, f64)> = spec
            .circumferential_grooves
            .iter()
            .map(|g| (g.centre_mm, 0.5 * g.width_mm))
            .collect();
        if grooves
            .windows(2)
            .any(|w| w[1].0 - w[1].1 <= w[0].0 + w[0].1)
        {
            return bad("circumferential grooves must be listed from −v to +v without overlap");
        }
        let edge = spec.tread_half_width_mm;
        if grooves
            .iter()
            .any(|&(c, h)| c - h <= -edge || c + h >= edge)
        {
            return bad("circumferential grooves must lie inside the tread");
        }
        let period = TAU * spec.pattern_radius_mm;
        let pitch = period / spec.pitches as f64;
        let mut rows = Vec::with_capacity(spec.rows.len());
        for (i, r) in spec.rows.iter().enumerate() {
            let v_min = if i == 0 {
                f64::NEG_INFINITY
            } else {
                grooves[i - 1].0
            };
            let v_max = grooves.get(i).map_or(f64::INFINITY, |g| g.0);
            let top_min = if i == 0 {
                -edge
            } else {
                grooves[i - 1].0 + grooves[i - 1].1
            };
            let top_max = grooves.get(i).map_or(edge, |g| g.0 - g.1);
            let angle = r.lateral_angle_deg.to_radians();
            if angle.abs() >= 1.2 {
                return bad("lateral groove angles must be under about 70°");
            }
            if r.lateral_width_mm <= 0.0 || r.lateral_width_mm >= pitch {
                return bad("lateral groove width must be positive and less than the pitch");
            }
            rows.push(Row {
                v_min,
                v_max,
                top_min,
                top_max,
                tan_angle: angle.tan(),
                cos_angle: angle.cos(),
                half_width: 0.5 * r.lateral_width_mm,
                phase: r.phase_fraction,
                sipes: r.sipes,
            });
        }
        let wall = WallProfile::new(spec.block_height_mm, &spec.wall)?;
        let shoulder = WallProfile::new(spec.block_height_mm, &spec.shoulder_wall)?;
        if spec.sipe.depth_mm >= spec.block_height_mm || spec.sipe.width_mm <= 0.0 {
            return bad("sipes must be narrower than the block and shallower than it");
        }
        let sipe = WallProfile::new(
            spec.sipe.depth_mm,
            &WallSpec {
                draft_deg: spec.sipe.draft_deg,
                top_radius_mm: 0.0,
                root_radius_mm: 0.0,
            },
        )?;
        Ok(BlockPattern {
            radius: spec.pattern_radius_mm,
            phase: spec.phase_deg.to_radians(),
            period,
            pitch,
            pitches: spec.pitches,
            tread_half_width: edge,
            grooves,
            rows,
            wall,
            shoulder,
            sipe,
            sipe_half_width: 0.5 * spec.sipe.width_mm,
            sipe_end_margin: spec.sipe.end_margin_mm,
        })
    }

    pub fn height(&self) -> f64 {
        self.wall.height()
    }

    pub fn half_width(&self) -> f64 {
        self.tread_half_width + self.shoulder.base_start()
    }

    pub fn pattern_radius(&self) -> f64 {
        self.radius
    }

    pub fn sample(&self, theta: f64, v: f64) -> PatternSample {
        if v.abs() >= self.half_width() {
            return PatternSample::base();
        }
        let x = wrap((theta - self.phase) * self.radius, self.period);
        let row_index = self
            .rows
            .iter()
            .position(|r| v < r.v_max)
            .unwrap_or(self.rows.len() - 1);
        let row = &self.rows[row_index];

        // Signed distance to the block outline: positive inside a block. Candidates: the
        // circumferential grooves next to the row, the tread edge, the row's lateral grooves.
        let mut inside = f64::INFINITY;
        let mut edge = Edge::Groove;
        let mut out_dir = [0.0, 0.0];
        for &(c, h) in &self.grooves {
            let d = (v - c).abs() - h;
            if d < inside {
                inside = d;
                out_dir = [0.0, if v < c { 1.0 } else { -1.0 }];
            }
        }
        // Lateral grooves: centrelines x = (k + phase)·pitch + v·tan(angle).
        let along = x - v * row.tan_angle;
        let s = along / self.pitch - row.phase;
        let k_near = s.round();
        let offset = (s - k_near) * self.pitch; // along x, from the nearest groove centreline
        let d_lateral = offset.abs() * row.cos_angle - row.half_width;
        if d_lateral < inside {
            inside = d_lateral;
            // Unit normal of the groove line in (x, v), pointing from the block into it.
            let n = Vector2::new(row.cos_angle, -row.cos_angle * row.tan_angle);
            let sign = if offset > 0.0 { -1.0 } else { 1.0 };
            out_dir = [sign * n.x, sign * n.y];
        }
        let d_edge = self.tread_half_width - v.abs();
        let shoulder_height = self.shoulder.height_at(-d_edge);
        let groove_height = self.wall.height_at(-inside);
        let (mut height, wall_profile_d) = if shoulder_height < groove_height {
            edge = Edge::Shoulder;
            out_dir = [0.0, v.signum()];
            (shoulder_height, -d_edge)
        } else {
            (groove_height, -inside)
        };
        let profile = match edge {
            Edge::Groove => &self.wall,
            Edge::Shoulder => &self.shoulder,
        };
        let zone = profile.zone(wall_profile_d);
        let lug_wall_distance = profile.distance_to_wall(wall_profile_d);
        let mut wall_distance = lug_wall_distance;
        let block = (s.floor() as i64).rem_euclid(self.pitches as i64) as u32;
        let feature = if zone == WallZone::Base {
            None
        } else {
            Some(row_index as u32 * self.pitches + block)
        };
        let mut class = match zone {
            WallZone::Top => SurfaceClass::Top,
            WallZone::Wall => SurfaceClass::Wall,
            WallZone::Base => SurfaceClass::Base,
        };
        let mut bulge = (zone == WallZone::Wall).then_some(out_dir);

        // Sipe: a slot parallel to the lateral grooves, midway between two of them.
        if row.sipes && feature.is_some() {
            let mid_offset = (s - s.floor() - 0.5) * self.pitch * row.cos_angle;
            let lo = row.top_min + self.sipe_end_margin;
            let hi = row.top_max - self.sipe_end_margin;
            let beyond_end = if v < lo {
                lo - v
            } else if v > hi {
                v - hi
            } else {
                0.0
            };
            let d_slot =
                (mid_offset * mid_offset + beyond_end * beyond_end).sqrt() - self.sipe_half_width;
            let cut = self.sipe.height_at(d_slot);
            if cut > 0.0 {
                let h = self.wall.height() - cut;
                if h < height {
                    height = h;
                    class = SurfaceClass::Wall;
                    bulge = None;
                }
            }
            let sipe_zone = self.sipe.distance_to_wall(d_slot);
            wall_distance = wall_distance.min(sipe_zone);
            if cut > 0.0 {
                wall_distance = 0.0;
            }
        }
        PatternSample {
            height,
            top_height: if feature.is_some() {
                self.wall.height()
            } else {
                height
            },
            feature,
            class,
            bulge_direction: bulge,
            wall_distance,
            lug_wall_distance,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{TreadSpec, TyreSpec};

    fn pattern() -> BlockPattern {
        match TyreSpec::suv().tread {
            TreadSpec::Blocks(b) => BlockPattern::new(&b).unwrap(),
            _ => unreachable!(),
        }
    }

    #[test]
    fn grooves_are_grooves_and_blocks_are_blocks() {
        let p = pattern();
        // Circumferential groove centre: bottom.
        for i in 0..100 {
            let s = p.sample(i as f64 * 0.06, 22.0);
            assert_eq!(s.height, 0.0);
            assert_eq!(s.class, SurfaceClass::Base);
        }
        // Sidewall: nothing.
        assert_eq!(p.sample(0.3, 140.0).height, 0.0);
        // Somewhere in each row there is a block top at full height.
        for v in [-80.0, -42.0, 0.0, 42.0, 80.0] {
            let tops = (0..500)
                .filter(|i| p.sample(*i as f64 * 0.002, v).class == SurfaceClass::Top)
                .count();
            assert!(tops > 100, "row at {v}: {tops}");
        }
    }

    #[test]
    fn periodic_in_pitch() {
        let p = pattern();
        let pitch = TAU / p.pitches as f64;
        for i in 0..300 {
            let theta = i as f64 * 0.0101;
            for v in [-90.0, -50.0, -10.0, 10.0, 50.0, 99.0] {
                let a = p.sample(theta, v);
                let b = p.sample(theta + pitch, v);
                assert!((a.height - b.height).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn sipes_cut_some_blocks() {
        let p = pattern();
        let deep = (0..5000)
            .map(|i| p.sample(i as f64 * 0.0004, 0.0))
            .filter(|s| (s.height - (12.0 - 6.0)).abs() < 1e-9)
            .count();
        assert!(deep > 0);
    }
}
