//! The FMI 3.0 rendering of the same models (issue 18), beside the FMI 2.0 layer and sharing
//! its variable tables: so far the generated `modelDescription.xml` ([`md`]).
pub mod md;
