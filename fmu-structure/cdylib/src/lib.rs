//! FMI 2.0 CS exports of marths_structure (filled in by the export layer's macro).
