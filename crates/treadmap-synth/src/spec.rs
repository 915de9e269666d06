//! What a synthetic tyre is made of: its inner meridian profile, rubber thickness, tread
//! pattern, tags and carcass stiffness. Two tyres are built in (`agri`, `suv`); any other can
//! be described with the same fields and is checked when the model is built.
//!
//! All lengths are millimetres, angles degrees, stiffnesses N and mm (MPa = N/mm²).

use serde::{Deserialize, Serialize};

/// A complete tyre description.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TyreSpec {
    /// Short name used in file names and `truth.json` (`agri`, `suv`).
    pub name: String,
    /// Size designation, for people (`280/70R16`).
    pub designation: String,
    pub profile: ProfileSpec,
    pub thickness: ThicknessSpec,
    pub tread: TreadSpec,
    pub tags: TagSpec,
    pub carcass: CarcassSpec,
    /// Default lateral half-width of the camera's view of the inner surface, as arc length
    /// `|v|` from the centreline (crown and upper sidewalls).
    pub camera_half_width_mm: f64,
}

/// The inner meridian as an arc chain (see [`crate::profile`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfileSpec {
    /// Radius of the inner surface on the centre plane.
    pub centreline_radius_mm: f64,
    /// Radius of the crown arc in the meridian section.
    pub crown_radius_mm: f64,
    /// `z` where the crown arc ends.
    pub crown_half_width_mm: f64,
    pub shoulder_radius_mm: f64,
    /// Turning angle of the tangent (from `+z` towards the axle) where the shoulder ends.
    pub shoulder_end_angle_deg: f64,
    /// Largest `|z|` of the inner surface.
    pub inner_half_width_mm: f64,
    /// Radius of the bead toe (on the rim's bead seat).
    pub bead_toe_radius_mm: f64,
    /// `|z|` of the bead toe.
    pub bead_toe_half_width_mm: f64,
    /// Turning angle at the toe: 90° ends radially, 85° gives a 5° tapered bead seat.
    pub bead_end_angle_deg: f64,
    /// Radius of the concave arc into the bead.
    pub bead_radius_mm: f64,
}

/// Rubber thickness along the inner normal, without the tread pattern.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThicknessSpec {
    /// Carcass and undertread under the tread (base of the lugs or grooves).
    pub crown_mm: f64,
    pub sidewall_mm: f64,
    /// At the bead toe: the width of the bead seat.
    pub bead_mm: f64,
    /// `|v|` where the crown thickness starts to change towards the sidewall, and where the
    /// sidewall thickness is reached.
    pub crown_to_sidewall_mm: [f64; 2],
    /// `|v|` where the thickness starts to grow towards the bead (reached at the toe).
    pub bead_ramp_start_mm: f64,
    /// Depth of the carcass's neutral (bending) surface below the inner surface.
    pub neutral_depth_mm: f64,
}

/// How the tread walls are shaped (both lugs and grooves).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    /// Draft: angle of the wall from the surface normal (walls are never vertical).
    pub draft_deg: f64,
    /// Radius of the rounded top edge.
    pub top_radius_mm: f64,
    /// Radius of the fillet at the root.
    pub root_radius_mm: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum TreadSpec {
    Chevron(ChevronSpec),
    Blocks(BlockSpec),
}

/// Agricultural chevron lugs, alternating left and right.
///
/// The pattern is drawn in a plane `(x, v)` with `x = (θ − phase)·pattern_radius` (arc
/// length round the tread) and `v` the chart coordinate across it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChevronSpec {
    pub pattern_radius_mm: f64,
    pub lugs_per_side: u32,
    pub lug_height_mm: f64,
    /// Width of the lug top, across the lug.
    pub lug_width_mm: f64,
    /// Centreline of a `+v` lug as `(x, v)` points from its inner end outwards; `−v` lugs are
    /// its mirror image, shifted by half a pitch.
    pub centreline_mm: Vec<[f64; 2]>,
    pub wall: WallSpec,
    /// Angle of the first `+v` lug's origin (degrees about `+z`, wheel frame).
    pub phase_deg: f64,
}

/// All-terrain blocks: circumferential grooves split the tread into rows, inclined lateral
/// grooves split rows into blocks, and some blocks carry a sipe.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlockSpec {
    pub pattern_radius_mm: f64,
    pub pitches: u32,
    pub block_height_mm: f64,
    /// `|v|` of the tread edge: beyond it the shoulder drops to the sidewall.
    pub tread_half_width_mm: f64,
    /// Centres (`v`) and top widths of the circumferential grooves.
    pub circumferential_grooves: Vec<GrooveSpec>,
    /// One entry per row, from `−v` to `+v` (rows = grooves + 1).
    pub rows: Vec<RowSpec>,
    pub wall: WallSpec,
    /// The drop at the tread edge (a wider, more drafted wall).
    pub shoulder_wall: WallSpec,
    pub sipe: SipeSpec,
    pub phase_deg: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GrooveSpec {
    pub centre_mm: f64,
    pub width_mm: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RowSpec {
    /// Angle of the lateral grooves from the axial direction.
    pub lateral_angle_deg: f64,
    pub lateral_width_mm: f64,
    /// Shift of the row's lateral grooves as a fraction of the pitch.
    pub phase_fraction: f64,
    /// Whether the row's blocks carry a sipe.
    pub sipes: bool,
}

/// A sipe: a narrow closed slot across the middle of a block, parallel to its lateral
/// grooves.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SipeSpec {
    pub width_mm: f64,
    pub depth_mm: f64,
    /// Distance the slot stops short of the block's edges.
    pub end_margin_mm: f64,
    pub draft_deg: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TagSpec {
    /// Wanted spacing along the inner centreline; the real spacing divides the circumference.
    pub spacing_mm: f64,
    /// Angle of tag 0 about `+z` (wheel frame, degrees from `+x`).
    pub first_tag_angle_deg: f64,
}

/// Stiffness of the carcass shell and the tread rubber for the mechanical model (a radial
/// carcass: meridians inextensible, hoop stiffness from the belt under the tread only).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CarcassSpec {
    /// Effective bending modulus: bending stiffness is `E·h³/12` with `h` the local rubber
    /// thickness without tread (MPa).
    pub bending_modulus_mpa: f64,
    /// Extra factors on the bending stiffness under the belt, round the tyre and across it
    /// (belt and tread stiffen the crown).
    pub crown_circumferential_factor: f64,
    pub crown_meridian_factor: f64,
    /// Factor on the bending stiffness at the bead (wire, apex, rim flange support), reached
    /// at the toe from the start of the bead thickness ramp.
    pub bead_stiffening: f64,
    /// Hoop (circumferential) membrane stiffness under the belt and in the sidewalls (N/mm).
    pub crown_membrane_n_per_mm: f64,
    pub sidewall_membrane_n_per_mm: f64,
    /// In-plane shear stiffness under the belt and in the sidewalls (N/mm).
    pub crown_shear_n_per_mm: f64,
    pub sidewall_shear_n_per_mm: f64,
    /// Compression modulus of the tread rubber bonded to the carcass (MPa): the contact
    /// pressure on a lug is this times its compression over its height.
    pub rubber_compression_modulus_mpa: f64,
}

impl TyreSpec {
    /// A 280/70R16 agricultural tyre: about 800 mm across, 280 mm wide, chevron lugs 30 mm
    /// high, carcass 12 mm under the tread.
    pub fn agri() -> TyreSpec {
        TyreSpec {
            name: "agri".into(),
            designation: "280/70R16 agricultural, chevron lugs".into(),
            profile: ProfileSpec {
                centreline_radius_mm: 358.0,
                crown_radius_mm: 300.0,
                crown_half_width_mm: 95.0,
                shoulder_radius_mm: 50.0,
                shoulder_end_angle_deg: 55.0,
                inner_half_width_mm: 131.0,
                bead_toe_radius_mm: 203.2,
                bead_toe_half_width_mm: 79.6,
                bead_end_angle_deg: 85.0,
                bead_radius_mm: 30.0,
            },
            thickness: ThicknessSpec {
                crown_mm: 12.0,
                sidewall_mm: 9.0,
                bead_mm: 21.0,
                crown_to_sidewall_mm: [100.0, 150.0],
                bead_ramp_start_mm: 200.0,
                neutral_depth_mm: 3.0,
            },
            tread: TreadSpec::Chevron(ChevronSpec {
                pattern_radius_mm: 400.0,
                lugs_per_side: 20,
                lug_height_mm: 30.0,
                lug_width_mm: 30.0,
                centreline_mm: vec![[0.0, -10.0], [35.0, 60.0], [112.0, 150.0]],
                wall: WallSpec {
                    draft_deg: 12.0,
                    top_radius_mm: 3.0,
                    root_radius_mm: 4.0,
                },
                phase_deg: 0.0,
            }),
            tags: TagSpec {
                spacing_mm: 40.0,
                first_tag_angle_deg: 0.0,
            },
            carcass: CarcassSpec {
                bending_modulus_mpa: 30.0,
                crown_circumferential_factor: 4.0,
                crown_meridian_factor: 5.0,
                bead_stiffening: 20.0,
                crown_membrane_n_per_mm: 10000.0,
                sidewall_membrane_n_per_mm: 100.0,
                crown_shear_n_per_mm: 150.0,
                sidewall_shear_n_per_mm: 60.0,
                rubber_compression_modulus_mpa: 20.0,
            },
            camera_half_width_mm: 150.0,
        }
    }

    /// A 265/70R17 all-terrain tyre: block tread 12 mm deep with circumferential and
    /// lateral grooves and sipes.
    pub fn suv() -> TyreSpec {
        let wall = WallSpec {
            draft_deg: 10.0,
            top_radius_mm: 1.0,
            root_radius_mm: 1.0,
        };
        TyreSpec {
            name: "suv".into(),
            designation: "265/70R17 all-terrain, blocks and sipes".into(),
            profile: ProfileSpec {
                centreline_radius_mm: 379.4,
                crown_radius_mm: 500.0,
                crown_half_width_mm: 85.0,
                shoulder_radius_mm: 30.0,
                shoulder_end_angle_deg: 55.0,
                inner_half_width_mm: 125.5,
                bead_toe_radius_mm: 215.9,
                bead_toe_half_width_mm: 77.0,
                bead_end_angle_deg: 85.0,
                bead_radius_mm: 28.0,
            },
            thickness: ThicknessSpec {
                crown_mm: 10.0,
                sidewall_mm: 7.0,
                bead_mm: 18.0,
                crown_to_sidewall_mm: [95.0, 125.0],
                bead_ramp_start_mm: 200.0,
                neutral_depth_mm: 2.5,
            },
            tread: TreadSpec::Blocks(BlockSpec {
                pattern_radius_mm: 401.0,
                pitches: 60,
                block_height_mm: 12.0,
                tread_half_width_mm: 100.0,
                circumferential_grooves: vec![
                    GrooveSpec {
                        centre_mm: -62.0,
                        width_mm: 8.0,
                    },
                    GrooveSpec {
                        centre_mm: -22.0,
                        width_mm: 9.0,
                    },
                    GrooveSpec {
                        centre_mm: 22.0,
                        width_mm: 9.0,
                    },
                    GrooveSpec {
                        centre_mm: 62.0,
                        width_mm: 8.0,
                    },
                ],
                rows: vec![
                    RowSpec {
                        lateral_angle_deg: 0.0,
                        lateral_width_mm: 7.0,
                        phase_fraction: 0.0,
                        sipes: false,
                    },
                    RowSpec {
                        lateral_angle_deg: -15.0,
                        lateral_width_mm: 6.0,
                        phase_fraction: 0.35,
                        sipes: true,
                    },
                    RowSpec {
                        lateral_angle_deg: 20.0,
                        lateral_width_mm: 6.0,
                        phase_fraction: 0.6,
                        sipes: true,
                    },
                    RowSpec {
                        lateral_angle_deg: 15.0,
                        lateral_width_mm: 6.0,
                        phase_fraction: 0.85,
                        sipes: true,
                    },
                    RowSpec {
                        lateral_angle_deg: 0.0,
                        lateral_width_mm: 7.0,
                        phase_fraction: 0.5,
                        sipes: false,
                    },
                ],
                wall,
                shoulder_wall: WallSpec {
                    draft_deg: 25.0,
                    top_radius_mm: 4.0,
                    root_radius_mm: 3.0,
                },
                sipe: SipeSpec {
                    width_mm: 1.0,
                    depth_mm: 6.0,
                    end_margin_mm: 3.0,
                    draft_deg: 8.0,
                },
                phase_deg: 0.0,
            }),
            tags: TagSpec {
                spacing_mm: 40.0,
                first_tag_angle_deg: 0.0,
            },
            carcass: CarcassSpec {
                bending_modulus_mpa: 30.0,
                crown_circumferential_factor: 8.0,
                crown_meridian_factor: 8.0,
                bead_stiffening: 20.0,
                crown_membrane_n_per_mm: 12000.0,
                sidewall_membrane_n_per_mm: 100.0,
                crown_shear_n_per_mm: 250.0,
                sidewall_shear_n_per_mm: 60.0,
                rubber_compression_modulus_mpa: 20.0,
            },
            camera_half_width_mm: 140.0,
        }
    }

    /// The built-in tyre of that name.
    pub fn by_name(name: &str) -> Option<TyreSpec> {
        match name {
            "agri" => Some(TyreSpec::agri()),
            "suv" => Some(TyreSpec::suv()),
            _ => None,
        }
    }

    /// Names accepted by [`TyreSpec::by_name`].
    pub const BUILT_IN: [&'static str; 2] = ["agri", "suv"];
}
