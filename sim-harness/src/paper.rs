//! Paper world (being written).
