//! Layer 11, the outputs: figures ([`plot`], PNG through plotters), NumPy archives ([`npz`]) and
//! the evaluation tables ([`tables`]: Markdown, CSV, box-and-strip figures) and a sweep's
//! ([`sweep`]: tables and a figure per metric against each swept field), and a fit's files
//! ([`mod@fit`]: the fitted TOML, the JSON result, the report). They render what the layers below
//! computed and compute nothing of their own.

pub mod files;
pub mod fit;
pub mod npz;
pub mod plot;
pub mod sweep;
pub mod tables;
