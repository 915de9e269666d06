//! Colour scales for scalar pictures.

/// How values map to colours.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ColourScale {
    /// Perceptually uniform, dark to light (thickness, clearance, heights).
    Viridis,
    /// Blue–green–yellow–red, the look of CloudCompare's default scalar scale.
    Turbo,
    /// Blue (negative) – white (zero) – red (positive), for signed distances; use a range
    /// symmetric about zero.
    Diverging,
    /// Black (low) to white (high): ink prints, masks.
    Ink,
}

impl ColourScale {
    /// Colour of `t` in [0, 1] (clamped).
    pub fn rgb(self, t: f64) -> [u8; 3] {
        let t = if t.is_finite() {
            t.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let c = match self {
            ColourScale::Viridis => colorous::VIRIDIS.eval_continuous(t),
            ColourScale::Turbo => colorous::TURBO.eval_continuous(t),
            // colorous' RED_BLUE runs red → blue; flip so that positive is red.
            ColourScale::Diverging => colorous::RED_BLUE.eval_continuous(1.0 - t),
            ColourScale::Ink => {
                let g = (t * 255.0).round() as u8;
                return [g, g, g];
            }
        };
        [c.r, c.g, c.b]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diverging_is_blue_white_red() {
        let low = ColourScale::Diverging.rgb(0.0);
        let mid = ColourScale::Diverging.rgb(0.5);
        let high = ColourScale::Diverging.rgb(1.0);
        assert!(low[2] > low[0], "negative end is blue: {low:?}");
        assert!(high[0] > high[2], "positive end is red: {high:?}");
        assert!(mid.iter().all(|&c| c > 230), "zero is near white: {mid:?}");
        assert_eq!(ColourScale::Ink.rgb(0.0), [0, 0, 0]);
    }
}
