"""NMEA 0183 both ways: the sentences the dual-antenna receiver sends (paper §2.2) and a
streaming reader that turns bytes back into epochs. Pure: no I/O, no clock.

Sentences (``GP`` talker by default; any talker is read):

* ``GGA`` — time, position, fix quality, satellites, HDOP, altitude and geoid separation;
* ``RMC`` — time, status, position, speed and course over ground, date, FAA mode;
* ``VTG`` — course and speed over ground, FAA mode;
* ``GST`` — position error statistics: σ of latitude, longitude and altitude;
* ``HDT`` — true heading of the antenna baseline (the dual-antenna heading);
* ``PSSN,HRP`` — Septentrio's proprietary attitude: heading, roll, pitch and their σ, satellites,
  attitude mode. Field order as Septentrio documents it:
  ``$PSSN,HRP,hhmmss.ss,ddmmyy,heading,roll,pitch,heading_sd,roll_sd,pitch_sd,sats,mode,
  magvar,E|W``; mode 0 no attitude, 1 float, 2 fixed ambiguities (two antennas), 3/4 the same
  with three antennas (roll too). Rowpilot writes roll although a two-antenna receiver leaves it
  empty, since the IMU/roll-compensation work needs it in the simulator. Sign convention
  assumed for HRP (the aeronautical one, to be checked against the receiver's manual): roll
  positive right side down, pitch positive nose UP. :class:`NmeaEpoch` holds Rowpilot's
  convention (``sensors/gnss.py``): roll positive left side up (the same sign), pitch positive
  nose DOWN (the opposite sign); the codec converts.

The package, one module per job:

* :mod:`~rowpilot.hw.nmea.epoch` — :class:`NmeaEpoch`, one receiver epoch, and the sentence types;
* :mod:`~rowpilot.hw.nmea.encoder` — epochs into sentences (what ``sim/nmea_receiver.py`` sends);
* :mod:`~rowpilot.hw.nmea.parser` — bytes into counted sentences and epochs, :class:`NmeaReader`;
* :mod:`~rowpilot.hw.nmea.summary` — what a whole log holds (``rowpilot gnss read``).
"""

from rowpilot.hw.nmea.encoder import (
    FAA_MODE,
    GGA_INDICATOR,
    HRP_MODE,
    checksum,
    encode_epoch,
    encode_gga,
    encode_gst,
    encode_hdt,
    encode_hrp,
    encode_rmc,
    encode_vtg,
    sentence,
    to_bytes,
)
from rowpilot.hw.nmea.epoch import KNOT_MPS, SENTENCE_TYPES, NmeaEpoch
from rowpilot.hw.nmea.parser import NmeaReader, NmeaStats, fix_quality_from_gga
from rowpilot.hw.nmea.summary import NmeaSummary, summarize_nmea

__all__ = [
    "FAA_MODE",
    "GGA_INDICATOR",
    "HRP_MODE",
    "KNOT_MPS",
    "SENTENCE_TYPES",
    "NmeaEpoch",
    "NmeaReader",
    "NmeaStats",
    "NmeaSummary",
    "checksum",
    "encode_epoch",
    "encode_gga",
    "encode_gst",
    "encode_hdt",
    "encode_hrp",
    "encode_rmc",
    "encode_vtg",
    "fix_quality_from_gga",
    "sentence",
    "summarize_nmea",
    "to_bytes",
]
