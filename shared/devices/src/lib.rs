//! Readers of the Linux sensor devices a companion computer flies on, beside the MAVLink
//! board of `rtflight-link`: gpsd's JSON protocol ([`gpsd`]), Linux IIO buffered capture
//! ([`iio`]), and the u-blox frames rtflight's stand-in GPS writes for gpsd ([`ubx`]).
//! Decoding is pure and allocation-free where it runs per sample; the readers are threads or
//! blocking reads owned by the source process that uses them.

pub mod gpsd;
pub mod iio;
pub mod iio_standin;
pub mod ubx;
