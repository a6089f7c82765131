//! Mitsuba 3 XML scenes (placeholder while the loader is written).
