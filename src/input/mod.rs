//! Everything that reads what a user gives: the rules for untrusted paths ([`paths`]), the on-disk
//! [`formats`] with their size budgets, the [`dataset`] kinds and their layout, scan [`lists`] and
//! [`subsets`], the [`labels`] maps, the dataset and sensor [`presets`], and the [`sensor`] a
//! recording was made with (surveyed, snapped to a preset, or read from a sensor file).
//! Imports only [`crate::core`] and [`crate::geometry`].

pub mod dataset;
pub mod formats;
pub mod labels;
pub mod lists;
pub mod paths;
pub mod presets;
pub mod sensor;
pub mod subsets;
