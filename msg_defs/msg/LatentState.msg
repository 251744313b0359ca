# beta-VAE latent of one camera image; the header stamp is the image's.
std_msgs/Header header
float32[] mean
float32[] log_var
