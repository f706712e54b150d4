{ "image_width": 640, "image_height": 480 }
