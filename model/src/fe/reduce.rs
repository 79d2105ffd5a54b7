//! FE → active model (filled in below).
