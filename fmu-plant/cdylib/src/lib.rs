//! FMI 2.0 CS exports of marths_plant (filled in by the export layer's macro).
