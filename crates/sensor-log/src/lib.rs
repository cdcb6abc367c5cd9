//! # sensor-log: readers for smartphone sensor logs
//!
//! Streaming readers for Indoor Location Competition path files, GetSensorData logfiles
//! (IPIN competitions) and the project's own CSV format.
