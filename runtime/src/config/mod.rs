//! Scene configuration: the located YAML tree and the typed scene schema.
pub mod node;
pub mod scene;
