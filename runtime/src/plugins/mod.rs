//! Skill plugins: finding and opening them, the handshake, the registry
//! the model checks missions against, the call types shared by inline and
//! hosted runs, and the out-of-process skill hosts.
//!
//! - [`library`]: opening a plugin library and checking its manifest.
//! - [`plugin`]: the search path and the [`plugin::Registry`].
//! - [`call`]: one skill call, inline or hosted.
//! - [`hosting`]: skill hosts (the default isolation) and their wire.

pub mod call;
pub mod hosting;
pub mod library;
pub mod plugin;
