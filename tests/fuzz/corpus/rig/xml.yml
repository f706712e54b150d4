<?xml version="1.0"?>
<opencv_storage>
<image_width>640</image_width>
</opencv_storage>
