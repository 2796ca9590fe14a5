//! The host's share of a sweep at GPU rates (filled in below).
