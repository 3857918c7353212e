//! Couplers between grainflow actors
