//! Running: the [`source`] layouts that list shapes (files, ShapeNet, MGN, 3D-FRONT, the
//! demo set), [`process`]ing one shape through every stage, the rank [`driver`] (shapes in
//! parallel, one writer), its [`lock`], its [`memory`] bound, pipeline [`config`] files,
//! [`progress`], the [`rebuild`] of a shape's input from its recorded source, the [`stamp`]
//! a planned shape's files must still have, and labelling a mesh held [`in_memory`] (the
//! Python binding's entry point).
//!
//! May use every lower part: [`geometry`](crate::geometry), [`mesh`](crate::mesh),
//! [`field`](crate::field), [`orient`](crate::orient), [`dataset`](crate::dataset).

pub mod config;
pub mod defaults;
pub mod driver;
pub mod in_memory;
pub mod lock;
pub mod memory;
pub mod process;
pub mod progress;
pub mod rebuild;
pub mod source;
pub mod stamp;
