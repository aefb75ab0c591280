//! Input checks shared by the handlers (ids, labels, ranges, cursors): see [`crate::app::validate`].

pub use crate::app::validate::*;
