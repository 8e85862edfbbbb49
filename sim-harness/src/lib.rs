//! placeholder-free start
