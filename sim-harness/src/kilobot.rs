//! Kilobot world (being written).
