//! Separating a full-tyre scan into its inner and outer surfaces.
