//! The host's errors in one place. Each area has its own error type, defined beside the code
//! that returns it and re-exported here; its variants carry what the message names (file,
//! field, value, flag) so that a caller can match on them. [`Error`] is any of them, with a
//! `From` for each, for callers that pass every failure up one path (as the `bdpm` CLI does).
//!
//! The `Display` of every error is the whole message the CLI prints, the text of its cause
//! included (an `io::Error`, toml's or exr's error); `source()` still returns that cause, typed,
//! so a report that prints the chain shows the cause's text twice.

pub use crate::accel::AccelError;
pub use bdpm_core::BvhError;

#[cfg(feature = "embree")]
pub use crate::embree::EmbreeError;
#[cfg(feature = "cli")]
pub use crate::{
    accum::AccumError,
    bench_rays::BenchError,
    cluster::{MergeError, PartError},
    compare::CompareError,
    image_io::{EncodeError, ExrError, ImageError},
    input::InputError,
    interrupt::SignalError,
    memory::MemoryError,
    output::OutputError,
    preview::PreviewError,
    render::{RenderError, SettingsError},
    report::ReportError,
    scene::meshfile::{MeshFileError, MeshProblem, PlyProblem, TransformError},
    scene::mitsuba::{DefineError, XmlError},
    scene::obj::ObjError,
    scene::{MtlError, SceneError, SceneErrorKind, SceneValue},
    session::{ReferenceError, WriteError},
};
#[cfg(feature = "cli")]
pub use bdpm_core::photon::GridError;

/// Any error of the host.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// [`AccelError`].
    #[error(transparent)]
    Accel(#[from] AccelError),
    /// [`BvhError`].
    #[error(transparent)]
    Bvh(#[from] BvhError),
    /// [`InputError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Input(#[from] InputError),
    /// [`OutputError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Output(#[from] OutputError),
    /// [`ImageError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Image(#[from] ImageError),
    /// [`ExrError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Exr(#[from] ExrError),
    /// [`EncodeError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Encode(#[from] EncodeError),
    /// [`SceneError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// [`ObjError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Obj(#[from] ObjError),
    /// [`MeshFileError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    MeshFile(#[from] MeshFileError),
    /// [`XmlError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Xml(#[from] XmlError),
    /// [`DefineError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Define(#[from] DefineError),
    /// A scene description that toml cannot write ([`crate::scene::export_toml`]).
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Export(#[from] toml::ser::Error),
    /// [`SettingsError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Settings(#[from] SettingsError),
    /// [`RenderError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Render(#[from] RenderError),
    /// [`GridError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Grid(#[from] GridError),
    /// [`MemoryError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Memory(#[from] MemoryError),
    /// [`ReportError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Report(#[from] ReportError),
    /// [`CompareError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Compare(#[from] CompareError),
    /// [`ReferenceError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Reference(#[from] ReferenceError),
    /// [`WriteError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Write(#[from] WriteError),
    /// [`PreviewError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Preview(#[from] PreviewError),
    /// [`BenchError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Bench(#[from] BenchError),
    /// [`SignalError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Signal(#[from] SignalError),
    /// [`AccumError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Accum(#[from] AccumError),
    /// [`MergeError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Merge(#[from] MergeError),
    /// [`PartError`].
    #[cfg(feature = "cli")]
    #[error(transparent)]
    Part(#[from] PartError),
    /// [`EmbreeError`].
    #[cfg(feature = "embree")]
    #[error(transparent)]
    Embree(#[from] EmbreeError),
}
