<?xml version="1.0"?>
<opencv_storage>
<image_width>640</image_width>
<image_height>480</image_height>
<camera_matrix type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    612.5 0. 318.25 0. 610.75 241.5 0. 0. 1.</data></camera_matrix>
<distortion_coefficients type_id="opencv-matrix">
  <rows>1</rows>
  <cols>5</cols>
  <dt>d</dt>
  <data>
    -0.28149999999999997 0.071199999999999999 0.00040999999999999999
    -0.00036999999999999999 -0.0088999999999999999</data></distortion_coefficients>
</opencv_storage>
