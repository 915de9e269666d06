pub mod bake;
pub mod convert;
pub mod info;
pub mod split;
