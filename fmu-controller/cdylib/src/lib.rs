//! FMI 2.0 CS exports of marths_controller (filled in by the export layer's macro).
