"""Robot drivers behind one protocol (:mod:`executive.drivers.protocol`)."""
