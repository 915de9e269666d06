pub mod bake;
pub mod compare;
pub mod contact;
pub mod convert;
pub mod info;
pub mod section;
pub mod split;
pub mod synth;
