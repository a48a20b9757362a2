//! softpneu's outputs, above the core crate: figures ([`plot`], PNG through plotters), NumPy
//! archives ([`npz`]), the evaluation tables ([`tables`]: Markdown, CSV, box-and-strip figures)
//! and a sweep's ([`sweep`]: tables and a figure per metric against each swept field), a fit's
//! files ([`mod@fit`]: the fitted TOML, the JSON result, the report), and the writing of files
//! into an output folder ([`files`]: staged, atomic, the folder locked). They render what the
//! core computed and compute nothing of their own; the command line and the Python bindings
//! use them, so the core crate carries no plotting or archive-writing dependency.

pub mod files;
pub mod fit;
pub mod npz;
pub mod plot;
pub mod sweep;
pub mod tables;
